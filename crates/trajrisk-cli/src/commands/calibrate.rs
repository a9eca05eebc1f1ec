//! `trajrisk calibrate`: fit a run's per-step variance scales again on the validation split of a
//! sample cache and replace its `calibration.json` (what `train` does after its last epoch).

use anyhow::{Context, Result, bail};
use trajrisk_cli::runs::{load_predictor, open_cache, sample_arrays, with_threads};
use trajrisk_data::Split;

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
        let min = args
            .min_variance_scale
            .unwrap_or(predictor.config.train.calibration_min_variance_scale);
        if !(min.is_finite() && min >= 0.0) {
            bail!("--min-variance-scale must be finite and >= 0, got {min}");
        }
        Ok(predictor.calibrate(&arrays, &val, min)?)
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
        "calibrated on {} validation windows (scales >= {}); wrote {}",
        calibration.samples,
        calibration.min_variance_scale,
        args.run.join(trajrisk_model::calibration::FILE).display()
    );
    Ok(())
}
