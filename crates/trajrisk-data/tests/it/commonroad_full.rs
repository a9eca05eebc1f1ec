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
    use trajrisk_data::causal::CausalMethod;
    use trajrisk_data::config::SmoothingMode;
    type Variant = (&'static str, Box<dyn Fn(&mut DataConfig)>);
    let variants: Vec<Variant> = vec![
        ("causal default", Box::new(|_c: &mut DataConfig| {})),
        (
            "whole_track",
            Box::new(|c: &mut DataConfig| c.smoothing.mode = SmoothingMode::WholeTrack),
        ),
        (
            "recorded (no smoothing)",
            Box::new(|c: &mut DataConfig| c.smoothing.commonroad = false),
        ),
        (
            "window, lookback 1 s",
            Box::new(|c: &mut DataConfig| c.smoothing.lookback_s = 1.0),
        ),
        (
            "window, lookback 2 s",
            Box::new(|c: &mut DataConfig| c.smoothing.lookback_s = 2.0),
        ),
        (
            "forward, lookback 2 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Forward;
                c.smoothing.lookback_s = 2.0;
            }),
        ),
        (
            "linear, fit 0.5 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Linear;
                c.smoothing.fit_s = 0.5;
            }),
        ),
        (
            "linear, fit 1 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Linear;
                c.smoothing.fit_s = 1.0;
            }),
        ),
        (
            "linear, fit 1.5 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Linear;
                c.smoothing.fit_s = 1.5;
            }),
        ),
        (
            "window, cut-off 0.5 Hz",
            Box::new(|c: &mut DataConfig| c.smoothing.cutoff_hz = 0.5),
        ),
        (
            "window, cut-off 1.5 Hz",
            Box::new(|c: &mut DataConfig| c.smoothing.cutoff_hz = 1.5),
        ),
        (
            "window, cut-off 2 Hz",
            Box::new(|c: &mut DataConfig| c.smoothing.cutoff_hz = 2.0),
        ),
        (
            "poly, fit 0.5 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Poly;
                c.smoothing.fit_s = 0.5;
            }),
        ),
        (
            "poly, fit 1 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Poly;
                c.smoothing.fit_s = 1.0;
            }),
        ),
        (
            "poly, fit 2 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Poly;
                c.smoothing.fit_s = 2.0;
            }),
        ),
        (
            "poly, fit 3 s",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.causal = CausalMethod::Poly;
                c.smoothing.fit_s = 3.0;
            }),
        ),
    ];
    for (mode, set) in &variants {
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
        let ca = score(&cache, Baseline::Ca, None).unwrap();
        let f = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        println!(
            "| {mode} | {} | {} | {} | {elapsed:.3} s ({:.3} s/MB) |",
            summary.windows.total(),
            f(&m.rmse_m),
            f(&ca.rmse_m),
            elapsed / (xml_bytes as f64 / 1e6),
        );
        if *mode == "causal default" {
            println!(
                "{} files, {:.2} MB of XML, {} vehicles, skipped {:?}",
                inputs.len(),
                xml_bytes as f64 / 1e6,
                summary.vehicles,
                summary.skipped_tracks
            );
        }
        assert!(summary.windows.total() > 400);
    }
}
