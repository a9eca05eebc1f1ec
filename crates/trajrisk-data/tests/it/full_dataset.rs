//! Checks on a full development recording; `#[ignore]`d, and reading the directory from
//! `TRAJRISK_HIGHD_DIR` (e.g. `../shared/data/highd-sim`).
//!
//! `TRAJRISK_HIGHD_DIR=../shared/data/highd-sim cargo test --release -p trajrisk-data --test it -- --ignored --nocapture`

use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::config::{DataConfig, SplitConfig, SplitKind};
use trajrisk_data::prepare::{Format, NoProgress, prepare};

use crate::env_path;

/// The constant-velocity RMSE at 5 s over all windows of recording 01 with the paper's
/// protocol, computed independently, is 3.11 m (recording 04: 3.08 m).
#[test]
#[ignore = "needs TRAJRISK_HIGHD_DIR"]
fn constant_velocity_matches_the_independent_figure() {
    let dir = env_path("TRAJRISK_HIGHD_DIR");
    let config = DataConfig {
        split: SplitConfig {
            kind: SplitKind::Legacy,
            ..SplitConfig::default()
        },
        ..DataConfig::default()
    };
    for (rec, expected_windows, expected_rmse5) in [("01", 7079, 3.107), ("04", 5983, 3.079)] {
        let out = tempfile::tempdir().unwrap();
        let cache_dir = out.path().join("cache");
        let input = dir.join(format!("{rec}_tracks.csv.gz"));
        let t = std::time::Instant::now();
        let summary = prepare(Format::Highd, &[input], &cache_dir, &config, &NoProgress).unwrap();
        let elapsed = t.elapsed().as_secs_f64();
        let cache = SampleCache::open(&cache_dir).unwrap();
        let m = score(&cache, Baseline::Cv, None).unwrap();
        println!(
            "recording {rec}: {} windows in {elapsed:.2} s, CV RMSE {:?}",
            summary.windows.total(),
            m.rmse_m
        );
        assert_eq!(summary.windows.total(), expected_windows);
        assert!(
            (m.rmse_m[4] - expected_rmse5).abs() / expected_rmse5 < 0.05,
            "{:?}",
            m.rmse_m
        );
    }
}

/// On the simulated NGSIM file, constant velocity from central differences of the raw noisy
/// positions gives 8.21 m at 5 s, and after the zero-phase 1 Hz filter 3.48 m (3755 windows),
/// computed independently with scipy's `filtfilt`.
#[test]
#[ignore = "needs TRAJRISK_NGSIM_FILE"]
fn ngsim_smoothing_matches_the_independent_figures() {
    let file = env_path("TRAJRISK_NGSIM_FILE");
    for (smooth, expected_rmse5) in [(true, 3.48), (false, 8.21)] {
        let mut config = DataConfig {
            split: SplitConfig {
                kind: SplitKind::Legacy,
                ..SplitConfig::default()
            },
            ..DataConfig::default()
        };
        config.smoothing.ngsim = smooth;
        // The independent figures smooth whole tracks (the paper's protocol).
        config.smoothing.mode = trajrisk_data::config::SmoothingMode::WholeTrack;
        let out = tempfile::tempdir().unwrap();
        let cache_dir = out.path().join("cache");
        let t = std::time::Instant::now();
        let summary = prepare(
            Format::Ngsim,
            std::slice::from_ref(&file),
            &cache_dir,
            &config,
            &NoProgress,
        )
        .unwrap();
        let elapsed = t.elapsed().as_secs_f64();
        let cache = SampleCache::open(&cache_dir).unwrap();
        let m = score(&cache, Baseline::Cv, None).unwrap();
        println!(
            "ngsim smooth={smooth}: {} windows in {elapsed:.2} s, CV RMSE {:?}",
            summary.windows.total(),
            m.rmse_m
        );
        assert_eq!(summary.windows.total(), 3755);
        assert!(
            (m.rmse_m[4] - expected_rmse5).abs() / expected_rmse5 < 0.05,
            "{:?}",
            m.rmse_m
        );
    }
}
