//! The history estimators compared on a whole data set: for every variant (the ranking of
//! docs/data-estimators.md), the windows of the paper's protocol (legacy split, so no window is
//! dropped at a time-block border) and the RMSE of constant velocity and constant acceleration
//! from the estimated state at t0, at 1 / 2 / 3 / 4 / 5 s, one Markdown row each.
//!
//! `cargo run --release -p trajrisk-data --example estimators -- ngsim ../shared/data/ngsim-sim`
//! `cargo run --release -p trajrisk-data --example estimators -- commonroad ../shared/data/real-us101`
//!
//! A CommonRoad directory is read without its 2020a files (the same traffic as the 2018a ones).

use std::path::PathBuf;

use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::config::{DataConfig, SplitConfig, SplitKind};
use trajrisk_data::prepare::{Format, NoProgress, prepare};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [format, dir] = args.as_slice() else {
        return Err("usage: estimators ngsim|commonroad DIR".into());
    };
    let dir = PathBuf::from(dir);
    let (format, inputs) = match format.as_str() {
        "ngsim" => (Format::Ngsim, vec![dir]),
        "commonroad" => {
            let mut inputs: Vec<PathBuf> = std::fs::read_dir(&dir)?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    let n = p.to_string_lossy();
                    n.ends_with(".xml.gz") && !n.contains("2020a")
                })
                .collect();
            inputs.sort();
            (Format::Commonroad, inputs)
        }
        other => return Err(format!("unknown format `{other}` (ngsim or commonroad)").into()),
    };
    println!("| history estimate | windows | CV RMSE, m | CA RMSE, m |");
    println!("|---|---|---|---|");
    for (name, set) in &estimator_variants() {
        let mut config = DataConfig {
            split: SplitConfig {
                kind: SplitKind::Legacy,
                ..SplitConfig::default()
            },
            ..DataConfig::default()
        };
        set(&mut config);
        let out = tempfile::tempdir()?;
        let cache_dir = out.path().join("cache");
        let summary = prepare(format, &inputs, &cache_dir, &config, &NoProgress)?;
        let cache = SampleCache::open(&cache_dir)?;
        let cv = score(&cache, Baseline::Cv, None)?;
        let ca = score(&cache, Baseline::Ca, None)?;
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
    Ok(())
}

/// A setting of the history estimator, by name.
type Variant = (&'static str, Box<dyn Fn(&mut DataConfig)>);

/// Every history estimator with the settings worth comparing (the ranking in the docs).
fn estimator_variants() -> Vec<Variant> {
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
