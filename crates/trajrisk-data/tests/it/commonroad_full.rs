//! Checks on the real CommonRoad scenarios; `#[ignore]`d, reading the directory from
//! `TRAJRISK_COMMONROAD_DIR` (e.g. `../shared/data/real-us101`).
//!
//! `TRAJRISK_COMMONROAD_DIR=../shared/data/real-us101 cargo test --release -p trajrisk-data --test it commonroad_full -- --ignored --nocapture`

use std::path::PathBuf;

use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::config::{DataConfig, SplitConfig, SplitKind};
use trajrisk_data::prepare::{Format, NoProgress, prepare};

use crate::env_path;

/// Reads and prepares every scenario (the 2018a files; the 2020a twins are the same traffic),
/// prints the time per MB of XML and the constant-velocity RMSE of all windows.
#[test]
#[ignore = "needs TRAJRISK_COMMONROAD_DIR"]
fn real_scenarios_prepare_fast_and_cv_is_ngsim_like() {
    let dir = env_path("TRAJRISK_COMMONROAD_DIR");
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
        .map(|p| {
            trajrisk_data::io::read_maybe_gz(p, trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES)
                .unwrap()
                .len() as u64
        })
        .sum();
    let variants = estimator_variants();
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

/// A setting of the history estimator, by name.
pub type Variant = (&'static str, Box<dyn Fn(&mut DataConfig)>);

/// Every history estimator with the settings worth comparing (the ranking in the docs).
pub fn estimator_variants() -> Vec<Variant> {
    use trajrisk_data::causal::CausalMethod;
    use trajrisk_data::config::SmoothingMode;
    use trajrisk_data::kalman::KalmanModel;
    let method = |m: CausalMethod, lookback_s: f64, fit_s: f64, cutoff_hz: f64| {
        Box::new(move |c: &mut DataConfig| {
            c.smoothing.causal = m;
            c.smoothing.lookback_s = lookback_s;
            c.smoothing.fit_s = fit_s;
            c.smoothing.cutoff_hz = cutoff_hz;
        }) as Box<dyn Fn(&mut DataConfig)>
    };
    let kalman = |model: KalmanModel, lookback_s: f64| {
        Box::new(move |c: &mut DataConfig| {
            c.smoothing.causal = CausalMethod::Kalman;
            c.smoothing.kalman_model = model;
            c.smoothing.lookback_s = lookback_s;
        }) as Box<dyn Fn(&mut DataConfig)>
    };
    use CausalMethod::{Forward, Linear, Poly, Window};
    use KalmanModel::{ConstantAcceleration as Ca, ConstantVelocity as Cv, Singer};
    vec![
        ("causal default", Box::new(|_c: &mut DataConfig| {})),
        (
            "whole_track",
            Box::new(|c: &mut DataConfig| c.smoothing.mode = SmoothingMode::WholeTrack),
        ),
        (
            "recorded (no smoothing)",
            Box::new(|c: &mut DataConfig| {
                c.smoothing.commonroad = false;
                c.smoothing.ngsim = false;
            }),
        ),
        ("kalman, singer", kalman(Singer, 0.0)),
        ("kalman, singer, lookback 2 s", kalman(Singer, 2.0)),
        ("kalman, constant acceleration", kalman(Ca, 0.0)),
        (
            "kalman, constant acceleration, lookback 2 s",
            kalman(Ca, 2.0),
        ),
        ("kalman, constant velocity", kalman(Cv, 0.0)),
        ("kalman, constant velocity, lookback 2 s", kalman(Cv, 2.0)),
        ("window, 1 Hz", method(Window, 0.0, 1.0, 1.0)),
        ("window, lookback 2 s", method(Window, 2.0, 1.0, 1.0)),
        ("window, cut-off 0.5 Hz", method(Window, 0.0, 1.0, 0.5)),
        ("window, cut-off 1.5 Hz", method(Window, 0.0, 1.0, 1.5)),
        ("forward, lookback 2 s", method(Forward, 2.0, 1.0, 1.0)),
        ("linear, fit 0.5 s", method(Linear, 0.0, 0.5, 1.0)),
        ("linear, fit 1 s", method(Linear, 0.0, 1.0, 1.0)),
        ("poly, fit 1 s", method(Poly, 0.0, 1.0, 1.0)),
        ("poly, fit 2 s", method(Poly, 0.0, 2.0, 1.0)),
        ("poly, fit 3 s", method(Poly, 0.0, 3.0, 1.0)),
    ]
}
