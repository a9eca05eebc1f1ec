//! `trajrisk assess`: one scene of a recording end to end: every vehicle around the ego
//! predicted in one batched call, the risk maps of every ego candidate (mean mode and
//! uncertainty-aware mode), the figure of the paper's Figs. 8-11 and a JSON summary.

use std::io::Write;

use anyhow::{Context, Result, bail};
use trajrisk::config::RunFile;
use trajrisk::runs::{ModelSource, data_for_model};
use trajrisk_cli::assessment::{Assessor, RecordedInstant, assess_to_files};
use trajrisk_data::prepare::{NoProgress, read_recordings};
use trajrisk_data::read::{RecordingChoice, choose_recording};
use trajrisk_data::samples::FrameIndex;

use crate::cli::AssessArgs;

pub fn run(args: &AssessArgs) -> Result<()> {
    let file = RunFile::load(args.config.as_deref())?;
    let (data, risk_config) = (file.data(), file.risk());
    // Real traffic (CommonRoad scenarios, NGSIM trajectories) gets the model fine-tuned on
    // real US-101 files; the simulated-traffic model scores 1.13 x constant velocity at 5 s
    // there (docs/model.md, "Real traffic").
    let real = matches!(
        args.format,
        crate::cli::DatasetFormat::Commonroad | crate::cli::DatasetFormat::Ngsim
    );
    let model = ModelSource::for_input(args.run.as_deref(), real);
    if args.run.is_none() {
        let kind = if real { "real" } else { "simulated" };
        eprintln!(
            "note: model {} (trained on {kind} traffic, chosen for this input format; --run \
             overrides)",
            model.label()
        );
    }
    let mut predictor = model.predictor(64)?;
    // The model's inputs are made as its training inputs were: with the run's history
    // estimator, whatever the configuration's (a shipped model keeps its own).
    let model_data = data_for_model(data, &predictor);
    if file.path.is_some() && data.smoothing != model_data.smoothing {
        eprintln!(
            "note: inputs made with the run's [data.smoothing] (causal = {:?}), not the \
             configuration's",
            model_data.smoothing.causal
        );
    }
    let data = &model_data;
    let (units, _) = read_recordings(args.format.format(), &args.input, data, &NoProgress, false)
        .context("reading the recording")?;
    let unit = match choose_recording(&units, args.recording) {
        Ok(i) => &units[i],
        Err(e @ RecordingChoice::Ambiguous(_)) => bail!("{e}; choose one with --recording"),
        Err(e) => bail!("{e}"),
    };
    let rec = &unit.recording;
    let proto = unit.protocol(data)?;
    let index = FrameIndex::new(rec);
    let label = model.label();
    let at = RecordedInstant {
        rec,
        index: &index,
        proto: &proto,
        ego_id: args.ego,
        frame: args.frame,
    };
    let assessor = Assessor {
        predictor: &mut predictor,
        model_label: &label,
        risk: risk_config,
        samples: args.samples,
        seed: args.seed,
    };
    let outcome = assess_to_files(at, assessor, &args.out)?;
    let (result, stem) = (&outcome.result, &outcome.stem);
    let ps = &outcome.scene;
    let recommended = &outcome.recommended;
    let ego_id = rec.tracks[ps.ego].track_id;
    let (predict_ms, risk_ms, uncertain_ms) = outcome.timing_ms;
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(result)?)?;
    } else {
        writeln!(
            out,
            "recording {} ego {} frame {}: {} vehicles around ({} predicted by the model); predict {predict_ms:.1} ms, risk map {risk_ms:.1} ms, uncertainty ({} samples) {uncertain_ms:.1} ms",
            rec.recording_id,
            ego_id,
            ps.frame,
            ps.others.len(),
            ps.predictions.iter().filter(|p| p.is_some()).count(),
            args.samples
        )?;
        writeln!(
            out,
            "recommended: {} at a_x = {:+.1} m/s² (max risk {:.3})",
            recommended.lateral.as_str(),
            recommended.accel_mps2,
            recommended.max_risk
        )?;
        writeln!(out, "figure: {}", stem.with_extension("png").display())?;
    }
    Ok(())
}
