//! Fuzzes the run configuration (TOML, one table per crate) as every command reads it, then
//! uses each table that validates: the data protocol at highD's and NGSIM's rates, a network
//! of that configuration, and the risk engine on a small scene.
#![no_main]

mod common;

// The binary's `config::load_table`, copied: the CLI's library half does not export it yet
// (h11's library layer will); keep the two in step.
fn load_table<T: serde::de::DeserializeOwned + Default>(
    path: Option<&std::path::Path>,
    name: &str,
) -> Result<T, String> {
    const TABLES: [&str; 4] = ["data", "model", "train", "risk"];
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("reading configuration {}: {e}", path.display()))?;
    let doc: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{}: not valid TOML: {e}", path.display()))?;
    for key in doc.keys() {
        if !TABLES.contains(&key.as_str()) {
            return Err(format!("{}: unknown table `[{key}]`", path.display()));
        }
    }
    match doc.get(name) {
        None => Ok(T::default()),
        Some(value) => value
            .clone()
            .try_into()
            .map_err(|e| format!("{}: in table `[{name}]`: {e}", path.display())),
    }
}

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
