//! Fuzzes the run configuration (TOML, one table per crate) as every command reads it, then
//! uses each table that validates: the data protocol at highD's and NGSIM's rates, a network
//! of that configuration, and the risk engine on a small scene.
#![no_main]

mod common;

use trajrisk::config::load_table;

const SCENE: &str = include_str!("../../testdata/scenes/car_following.json");

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = common::scratch().join("config");
    let path = common::put(&dir, "config.toml", Some(data));
    let p = Some(path.as_path());
    match load_table::<trajrisk_data::DataConfig>(p, "data") {
        Ok(c) => {
            for hz in [25.0, 10.0] {
                let _ = c.protocol(hz);
            }
        }
        Err(e) => common::assert_names_file(&e, &[&path]),
    }
    match load_table::<trajrisk_model::config::ModelConfig>(p, "model") {
        Ok(c) => {
            if c.validate().is_ok() {
                let _ = trajrisk_model::engine::Engine::new(&c, 2, 1);
            }
        }
        Err(e) => common::assert_names_file(&e, &[&path]),
    }
    if let Err(e) = load_table::<trajrisk_model::config::TrainConfig>(p, "train") {
        common::assert_names_file(&e, &[&path]);
    }
    match load_table::<trajrisk_risk::RiskConfig>(p, "risk") {
        Ok(c) => {
            if let Ok(scene) = serde_json::from_str::<trajrisk_core::scene::Scene>(SCENE) {
                if let Ok(a) = trajrisk_risk::assess(&scene, &c) {
                    for cand in &a.candidates {
                        assert!((0.0..=1.0).contains(&cand.max_risk));
                    }
                }
            }
        }
        Err(e) => common::assert_names_file(&e, &[&path]),
    }
});
