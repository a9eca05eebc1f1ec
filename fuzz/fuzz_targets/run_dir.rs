//! Fuzzes loading a run directory as `eval`, `assess --run` and the demo do: the input is
//! `config.toml`, `normalization.json`, `model.safetensors` and `calibration.json` (absent when
//! the input has three parts) joined by the separator (seeds: a tiny run trained on
//! `testdata/`). A run that loads must predict proper laws: finite Gaussians, and degrees of
//! freedom that give every step a mean.
#![no_main]

mod common;

use trajrisk_model::predictor::Predictor;
use trajrisk_model::train::files;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let parts = common::split(data, 4);
    let dir = common::scratch().join("run");
    let [config, norm, weights, calibration]: [_; 4] = common::put_run_files(
        &dir,
        &[
            (files::CONFIG, parts[0]),
            (files::NORMALIZATION, parts[1]),
            (files::WEIGHTS, parts[2]),
            (trajrisk_model::calibration::FILE, parts[3]),
        ],
    )
    .try_into()
    .expect("four paths");
    match Predictor::load(&dir, 2) {
        Ok(mut p) => {
            let m = &p.config.model;
            let samples =
                trajrisk_model::synthetic::OwnedSamples::highway(2, m.history_len, m.future_len, 1);
            if let Ok(preds) = p.predict(&samples.arrays()) {
                for pred in preds {
                    assert!(pred.is_valid(), "improper law: {pred:?}");
                    for g in &pred.steps {
                        assert!([g.mu_x_m, g.mu_y_m, g.sigma_x_m, g.sigma_y_m, g.rho].iter().all(|v| v.is_finite()), "non-finite prediction");
                    }
                }
            }
        }
        Err(e) => common::assert_names_file(&e, &[&config, &norm, &weights, &calibration, &dir]),
    }
});
