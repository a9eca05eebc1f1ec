//! The history estimators on a full NGSIM-format recording; `#[ignore]`d, reading the
//! directory from `TRAJRISK_NGSIM_DIR` (e.g. `../shared/data/ngsim-sim`).
//!
//! `TRAJRISK_NGSIM_DIR=../shared/data/ngsim-sim cargo test --release -p trajrisk-data --test it ngsim_full -- --ignored --nocapture`

use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::config::{DataConfig, SplitConfig, SplitKind};
use trajrisk_data::prepare::{Format, NoProgress, prepare};

use crate::commonroad_full::estimator_variants;
use crate::env_path;

/// Prepares every recording of the directory with each estimator and prints constant
/// velocity and acceleration from the state at t0 over all windows (legacy split: no window
/// dropped at a time-block border).
#[test]
#[ignore = "needs TRAJRISK_NGSIM_DIR"]
fn every_estimator_on_ngsim_recordings() {
    let dir = env_path("TRAJRISK_NGSIM_DIR");
    for (name, set) in &estimator_variants() {
        let mut config = DataConfig {
            split: SplitConfig {
                kind: SplitKind::Legacy,
                ..SplitConfig::default()
            },
            ..DataConfig::default()
        };
        set(&mut config);
        let out = tempfile::tempdir().unwrap();
        let cache_dir = out.path().join("cache");
        let summary = prepare(
            Format::Ngsim,
            std::slice::from_ref(&dir),
            &cache_dir,
            &config,
            &NoProgress,
        )
        .unwrap();
        let cache = SampleCache::open(&cache_dir).unwrap();
        let cv = score(&cache, Baseline::Cv, None).unwrap();
        let ca = score(&cache, Baseline::Ca, None).unwrap();
        let f = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        println!(
            "| {name} | {} | {} | {} |",
            summary.windows.total(),
            f(&cv.rmse_m),
            f(&ca.rmse_m)
        );
    }
}
