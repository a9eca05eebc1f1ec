//! `trajrisk screen`: every vehicle of whole recordings every few seconds, its gap, headways,
//! box TTC and (unless `--no-predict`) predictive risk, written as a Parquet table; the
//! critical instants counted, the worst listed with what `assess` needs.

use std::io::Write;

use anyhow::{Result, bail};
use trajrisk::config::RunFile;
use trajrisk::progress::Bar;
use trajrisk::screen::critical::{Thresholds, critical};
use trajrisk::screen::{ScreenJob, ScreenOptions, run_job};

use crate::cli::ScreenArgs;

pub fn run(args: &ScreenArgs) -> Result<()> {
    let thresholds = Thresholds {
        ttc_s: args.ttc_below_s,
        thw_s: args.thw_below_s,
        p_contact: args.p_contact_above,
    };
    for (flag, v) in [
        ("--ttc-below-s", thresholds.ttc_s),
        ("--thw-below-s", thresholds.thw_s),
        ("--p-contact-above", thresholds.p_contact),
    ] {
        if !v.is_finite() {
            bail!("{flag} must be a finite number, got {v}");
        }
    }
    let file = RunFile::load(args.config.as_deref())?;
    let job = ScreenJob {
        format: args.format.format(),
        inputs: &args.input,
        run_file: &file,
        run: args.run.as_deref(),
        predict: !args.no_predict,
        options: ScreenOptions {
            every_s: args.every_s,
            ..ScreenOptions::default()
        },
        out: &args.out,
        first_recording_id: None,
    };
    let bar = Bar::new(false);
    let result = run_job(&job, &bar);
    bar.finish();
    let result = result?;
    let report = critical(
        &result.screen,
        job.format,
        &args.input,
        &thresholds,
        args.worst,
        args.out.clone(),
    );
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
        return Ok(());
    }
    let s = &report.summary;
    writeln!(
        out,
        "{} rows ({} recordings, {} instants) -> {}",
        s.rows,
        s.recordings,
        s.instants,
        args.out.display()
    )?;
    match &result.model {
        Some(model) => {
            let missing: Vec<String> = s
                .not_assessed
                .iter()
                .map(|(why, n)| format!("{n} {}", why.as_str()))
                .collect();
            writeln!(
                out,
                "predictive columns ({model}): {} rows assessed{}",
                s.assessed,
                if missing.is_empty() {
                    String::new()
                } else {
                    format!(", not assessed: {}", missing.join(", "))
                }
            )?;
        }
        None => writeln!(out, "predictive columns: not computed (--no-predict)")?,
    }
    let c = &report.counts;
    writeln!(
        out,
        "critical rows: {} with ttc_s < {} s, {} with ttc_1d_s < {} s, {} with thw_s < {} s, {} with p_contact > {}; {} vehicles",
        c.ttc_s,
        thresholds.ttc_s,
        c.ttc_1d_s,
        thresholds.ttc_s,
        c.thw_s,
        thresholds.thw_s,
        c.p_contact,
        thresholds.p_contact,
        c.vehicles
    )?;
    for w in report.worst.iter().take(5) {
        writeln!(
            out,
            "  recording {} vehicle {} frame {} ({}): {}",
            w.row.recording,
            w.row.vehicle_id,
            w.row.frame,
            w.criteria.join(", "),
            w.assess.command
        )?;
    }
    Ok(())
}
