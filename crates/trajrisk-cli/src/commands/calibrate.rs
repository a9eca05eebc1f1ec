//! `trajrisk calibrate`: fit a run's per-step variance scales again on the validation split of a
//! sample cache and replace its `calibration.json` (what `train` does after its last epoch).

use anyhow::{Context, Result, bail};
use trajrisk_cli::runs::{load_predictor, open_cache, sample_arrays, with_threads};
use trajrisk_data::Split;
use trajrisk_model::calibration::ScaleRule;

use crate::cli::CalibrateArgs;

pub fn run(args: &CalibrateArgs) -> Result<()> {
    let cache = open_cache(&args.data)?;
    let arrays = sample_arrays(&cache)?;
    let val = cache.indices(Some(Split::Val))?;
    if val.is_empty() {
        bail!(
            "sample cache {} has no validation windows",
            args.data.display()
        );
    }
    let calibration = with_threads(args.threads, || -> Result<_> {
        let mut predictor = load_predictor(&args.run, 256)?;
        let train = &predictor.config.train;
        let rule = ScaleRule {
            min_variance_scale: args
                .min_variance_scale
                .unwrap_or(train.calibration_min_variance_scale),
            confidence_z: args.confidence_z.unwrap_or(train.calibration_confidence_z),
        };
        for (flag, v) in [
            ("--min-variance-scale", rule.min_variance_scale),
            ("--confidence-z", rule.confidence_z),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                bail!("{flag} must be finite and >= 0, got {v}");
            }
        }
        Ok(predictor.calibrate(&arrays, &val, rule)?)
    })??;
    calibration
        .write(&args.run)
        .with_context(|| format!("writing the calibration of {}", args.run.display()))?;
    let step_s = calibration.step_s;
    println!(
        "{:>6} {:>10} {:>11} {:>10}",
        "t_s", "scale", "NLL before", "NLL after"
    );
    for (k, c) in calibration.variance_scale.iter().enumerate() {
        if (k + 1) % 5 == 0 || k == 0 {
            println!(
                "{:>6.1} {c:>10.3} {:>11.3} {:>10.3}",
                (k + 1) as f64 * step_s,
                calibration.nll_before[k],
                calibration.nll_after[k]
            );
        }
    }
    eprintln!(
        "calibrated on {} validation windows (the scale nearest 1 within {} standard errors of \
         the maximum-likelihood one, at least {}); wrote {}",
        calibration.samples,
        calibration.confidence_z,
        calibration.min_variance_scale,
        args.run.join(trajrisk_model::calibration::FILE).display()
    );
    Ok(())
}
