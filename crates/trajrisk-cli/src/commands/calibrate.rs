//! `trajrisk calibrate`: fit a run's per-step law (a Student t's scale and degrees of freedom,
//! or a Gaussian's variance scale) again on the validation split of a sample cache and replace
//! its `calibration.json` (what `train` does after its last epoch).

use anyhow::{Context, Result, bail};
use trajrisk::runs::{load_predictor, open_cache, sample_arrays, with_threads};
use trajrisk_data::Split;
use trajrisk_model::calibration::{CalibrationLaw, ScaleRule};

use crate::cli::{CalibrateArgs, LawArg};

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
            law: match args.law {
                Some(LawArg::Gaussian) => CalibrationLaw::Gaussian,
                Some(LawArg::StudentT) => CalibrationLaw::StudentT,
                Some(LawArg::StudentTMaxLikelihood) => CalibrationLaw::StudentTMaxLikelihood,
                None => train.calibration_law,
            },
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
        "{:>6} {:>10} {:>8} {:>8} {:>11} {:>10}",
        "t_s", "scale", "dof", "x/y", "NLL before", "NLL after"
    );
    for (k, c) in calibration.variance_scale.iter().enumerate() {
        if (k + 1) % 5 == 0 || k == 0 {
            let dof = calibration
                .dof
                .get(k)
                .map_or_else(|| "inf".to_owned(), |v| format!("{v:.2}"));
            let ratio = calibration.axis_ratio.get(k).copied().unwrap_or(1.0);
            println!(
                "{:>6.1} {c:>10.3} {dof:>8} {ratio:>8.3} {:>11.3} {:>10.3}",
                (k + 1) as f64 * step_s,
                calibration.nll_before[k],
                calibration.nll_after[k]
            );
        }
    }
    let file = args.run.join(trajrisk_model::calibration::FILE);
    match calibration.law {
        CalibrationLaw::StudentT | CalibrationLaw::StudentTMaxLikelihood => eprintln!(
            "calibrated a Student t on {} validation windows (axis ratio, scale and degrees of \
             freedom per step; method {}; NLL before: the network's Gaussians); wrote {}",
            calibration.samples,
            calibration.method,
            file.display()
        ),
        CalibrationLaw::Gaussian => eprintln!(
            "calibrated a Gaussian on {} validation windows (the scale nearest 1 within {} \
             standard errors of the maximum-likelihood one, at least {}; method {}); wrote {}",
            calibration.samples,
            calibration.confidence_z,
            calibration.min_variance_scale,
            calibration.method,
            file.display()
        ),
    }
    Ok(())
}
