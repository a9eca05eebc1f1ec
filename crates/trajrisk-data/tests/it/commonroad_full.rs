//! Checks on the real CommonRoad scenarios; `#[ignore]`d, reading the directory from
//! `TRAJRISK_COMMONROAD_DIR` (e.g. `../shared/data/real-us101`).
//!
//! `TRAJRISK_COMMONROAD_DIR=../shared/data/real-us101 cargo test --release -p trajrisk-data --test it commonroad_full -- --ignored --nocapture`

use std::path::PathBuf;

use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::config::{DataConfig, SplitConfig, SplitKind};
use trajrisk_data::prepare::{Format, NoProgress, prepare};

fn dir() -> Option<PathBuf> {
    std::env::var_os("TRAJRISK_COMMONROAD_DIR").map(PathBuf::from)
}

/// Reads and prepares every scenario (the 2018a files; the 2020a twins are the same traffic),
/// prints the time per MB of XML and the constant-velocity RMSE of all windows.
#[test]
#[ignore = "needs TRAJRISK_COMMONROAD_DIR"]
fn real_scenarios_prepare_fast_and_cv_is_ngsim_like() {
    let Some(dir) = dir() else { return };
    let mut inputs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.to_string_lossy();
            n.ends_with(".xml.gz") && !n.contains("2020a")
        })
        .collect();
    inputs.sort();
    let xml_bytes: u64 = inputs
        .iter()
        .map(|p| trajrisk_data::io::read_maybe_gz(p).unwrap().len() as u64)
        .sum();
    for mode in ["default", "legacy"] {
        let mut config = DataConfig {
            split: SplitConfig {
                kind: SplitKind::Legacy,
                ..SplitConfig::default()
            },
            ..DataConfig::default()
        };
        if mode == "legacy" {
            config.smoothing.commonroad = false;
        }
        let out = tempfile::tempdir().unwrap();
        let cache_dir = out.path().join("cache");
        let t = std::time::Instant::now();
        let summary = prepare(
            Format::Commonroad,
            &inputs,
            &cache_dir,
            &config,
            &NoProgress,
        )
        .unwrap();
        let elapsed = t.elapsed().as_secs_f64();
        let cache = SampleCache::open(&cache_dir).unwrap();
        let m = score(&cache, Baseline::Cv, None).unwrap();
        println!(
            "{mode}: {} files, {:.2} MB of XML, {} windows, {} vehicles, skipped {:?}, in {elapsed:.3} s ({:.3} s/MB); CV RMSE {:?}",
            inputs.len(),
            xml_bytes as f64 / 1e6,
            summary.windows.total(),
            summary.vehicles,
            summary.skipped_tracks,
            elapsed / (xml_bytes as f64 / 1e6),
            m.rmse_m
        );
        assert!(summary.windows.total() > 400);
    }
}
