//! `trajrisk replay`: every ego of the recordings every few seconds assessed as `assess` does,
//! its recommendation checked against the other vehicles' recorded futures, beside the same
//! engine fed constant-velocity predictions, and the reliability of P(contact).

use std::io::Write;

use anyhow::{Context, Result};
use trajrisk::config::RunFile;
use trajrisk::progress::Bar;
use trajrisk::replay::{ReplayOptions, replay};
use trajrisk::runs::{ModelSource, data_for_model};
use trajrisk_cli::figures::write_reliability_diagram;
use trajrisk_cli::report::replay_report;
use trajrisk_data::prepare::{NoProgress, read_recordings};

use crate::cli::{DatasetFormat, ReplayArgs};

pub fn run(args: &ReplayArgs) -> Result<()> {
    let file = RunFile::load(args.config.as_deref())?;
    let risk_config = file.risk();
    let real = matches!(
        args.format,
        DatasetFormat::Commonroad | DatasetFormat::Ngsim
    );
    let model = ModelSource::for_input(args.run.as_deref(), real);
    let mut predictor = model.predictor(64)?;
    let data = data_for_model(file.data(), &predictor);
    let (units, _) = read_recordings(args.format.format(), &args.input, &data, &NoProgress, false)
        .context("reading the recordings")?;
    let options = ReplayOptions {
        every_s: args.every_s,
        samples: args.samples,
        seed: args.seed,
        candidates: args.candidates,
        ..ReplayOptions::default()
    };
    let bar = Bar::new(args.json);
    let result = replay(&units, &data, &mut predictor, risk_config, &options, &bar);
    bar.finish();
    let result = result?;
    let report = replay_report(&result.summary, &model.label());
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let json = dir.join("replay.json");
        std::fs::write(&json, serde_json::to_string_pretty(&result)?)
            .with_context(|| format!("writing {}", json.display()))?;
        let md = dir.join("replay.md");
        std::fs::write(&md, &report).with_context(|| format!("writing {}", md.display()))?;
        write_reliability_diagram(dir, &result.summary)?;
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&result)?)?;
    } else {
        write!(out, "{report}")?;
        if let Some(dir) = &args.out {
            writeln!(out, "wrote {}", dir.display())?;
        }
    }
    Ok(())
}
