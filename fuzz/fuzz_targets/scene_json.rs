//! Fuzzes the scene JSON of `trajrisk risk`: parsing, validation, and the risk engine on every
//! scene that validates (default configuration), which must finish fast and give risks in
//! [0, 1].
#![no_main]

mod common;

use trajrisk_core::scene::Scene;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let de = &mut serde_json::Deserializer::from_str(text);
    let Ok(scene) = serde_path_to_error::deserialize::<_, Scene>(de) else {
        return;
    };
    if scene.validate().is_err() {
        return;
    }
    let config = trajrisk_risk::RiskConfig::default();
    match trajrisk_risk::assess(&scene, &config) {
        Ok(a) => {
            for c in &a.candidates {
                assert!((0.0..=1.0).contains(&c.max_risk), "risk {} outside [0, 1]", c.max_risk);
            }
        }
        Err(_) => {}
    }
});
