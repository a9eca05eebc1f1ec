//! Fuzzes reading a training checkpoint as `train --resume` does (the run's `config.toml` and
//! `normalization.json` fixed, the checkpoint from the input). What loads must be finite.
#![no_main]

mod common;

use trajrisk_model::train::{files, read_checkpoint};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let parts = common::split(data, 3);
    let dir = common::scratch().join("ckpt");
    let [config, norm, ckpt]: [_; 3] = common::put_run_files(
        &dir,
        &[
            (files::CONFIG, parts[0]),
            (files::NORMALIZATION, parts[1]),
            (files::CHECKPOINT, parts[2]),
        ],
    )
    .try_into()
    .expect("three paths");
    let Ok(run_config) = trajrisk_model::train::read_config(&dir) else {
        return;
    };
    match read_checkpoint(&dir, &run_config) {
        Ok(resumed) => {
            assert!(resumed.params.iter().all(|v| v.is_finite()));
            assert!(resumed.adam.m.iter().all(|v| v.is_finite()));
        }
        Err(e) => common::assert_names_file(&e, &[&config, &norm, &ckpt, &dir]),
    }
});
