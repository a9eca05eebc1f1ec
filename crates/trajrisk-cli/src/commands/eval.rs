//! `trajrisk eval`: score a trained run on a split of a sample cache with the shared metrics
//! (RMSE, NLL and 1-σ / 2-σ coverage per horizon, ADE, FDE), with the run's calibrated law
//! applied when it has one (`"calibrated"` in the JSON says whether, `"law"` which:
//! `"gaussian"`, also for an uncalibrated run, or `"student_t"` / `"student_t_max_likelihood"`).
//! A run with manoeuvre modes adds the modes' figures; its RMSE, ADE and FDE are then the most
//! probable mode's, its NLL and coverage the mixture's (see `trajrisk_core::mixture`).

use anyhow::Result;
use serde_json::json;
use trajrisk::runs::{ModelSource, evaluate_run, open_cache};
use trajrisk_cli::report::{metrics_table, modes_line, nll_line};
use trajrisk_data::Split;
use trajrisk_model::calibration::{Calibration, CalibrationLaw};

use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> Result<()> {
    let cache = open_cache(&args.data)?;
    let split = args.split.split();
    let m = evaluate_run(
        &ModelSource::Run(args.run.clone()),
        &cache,
        split,
        args.threads,
    )?;
    let split_name = split.map_or("all", Split::name);
    let calibration = Calibration::read(&args.run)?;
    let law = calibration
        .as_ref()
        .map_or(CalibrationLaw::Gaussian, |c| c.law);
    if args.json {
        // Every figure of the metrics (with modes: `modes`, `min_ade_m`, `min_fde_m`,
        // `miss_rate_2m`, `manoeuvre_accuracy`, `brier_lateral` too), and the law.
        let mut out = serde_json::to_value(&m)?;
        out["calibrated"] = json!(calibration.is_some());
        out["law"] = json!(law.name());
        println!("{}", serde_json::to_string(&out)?);
    } else {
        print!("{}", metrics_table(&format!("model ({split_name})"), &m));
        print!("{}", nll_line(&m));
        if let Some(modes) = &m.modes {
            println!("{}", modes_line(modes));
        }
        if law.is_student_t() {
            println!(
                "law: a bivariate Student t per step (calibration.json); NLL of the t, coverage \
                 of its ellipses of mass 0.393 / 0.865 and of its marginals' central 0.683"
            );
        }
    }
    Ok(())
}
