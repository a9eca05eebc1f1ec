//! `trajrisk assess`: one scene of a recording end to end: every vehicle around the ego
//! predicted in one batched call, the risk maps of every ego candidate (mean mode and
//! uncertainty-aware mode), the figure of the paper's Figs. 8-11 and a JSON summary.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde_json::json;
use trajrisk_cli::pipeline::{
    PredictedScene, SceneOptions, UncertainAssessment, assess_uncertain, ground_truth,
    max_errors_m, predict_scene,
};
use trajrisk_data::DataConfig;
use trajrisk_data::prepare::{NoProgress, read_recordings};
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::{Lateral, RiskConfig, assess};

use crate::cli::AssessArgs;
use crate::commands::prepare::format_of;
use crate::config::load_table;
use crate::figures::{MapPanel, SceneFigure, VehicleSeries, write_scene_figure};

/// The model shipped in the repository (issue 5), used when `--run` is not given.
pub const SHIPPED_MODEL: &str = "models/csp-gan-lstm-highd-sim";

/// The shipped model's directory: relative to the working directory, else to the repository
/// this binary was built from.
pub fn default_run() -> Result<PathBuf> {
    let candidates = [
        PathBuf::from(SHIPPED_MODEL),
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(SHIPPED_MODEL),
    ];
    candidates
        .iter()
        .find(|p| p.join("model.safetensors").is_file())
        .cloned()
        .with_context(|| {
            format!(
                "no --run given and no shipped model at {} (pass --run DIR of a `trajrisk train` run)",
                candidates[1].display()
            )
        })
}

/// Checks that a run directory has weights before loading it, so the error says which.
pub fn load_predictor(run: &Path, max_batch: usize) -> Result<Predictor> {
    if !run.is_dir() {
        bail!("run directory {} does not exist", run.display());
    }
    if !run.join("model.safetensors").is_file() {
        bail!(
            "run directory {} has no model.safetensors (is training finished? `trajrisk train --out {}`)",
            run.display(),
            run.display()
        );
    }
    Predictor::load(run, max_batch)
        .with_context(|| format!("loading the model in {}", run.display()))
}

pub fn run(args: &AssessArgs) -> Result<()> {
    let data: DataConfig = load_table(args.config.as_deref(), "data")?;
    let risk_config: RiskConfig = load_table(args.config.as_deref(), "risk")?;
    let run_dir = match &args.run {
        Some(r) => r.clone(),
        None => default_run()?,
    };
    let mut predictor = load_predictor(&run_dir, 64)?;
    let (units, _) = read_recordings(
        format_of(args.format),
        &args.input,
        &data,
        &NoProgress,
        false,
    )
    .context("reading the recording")?;
    let unit = match args.recording {
        Some(id) => units
            .iter()
            .find(|u| u.recording.recording_id == id)
            .with_context(|| format!("recording {id} is not among the inputs"))?,
        None if units.len() == 1 => &units[0],
        None => bail!(
            "the input holds {} recordings ({}); choose one with --recording",
            units.len(),
            units
                .iter()
                .map(|u| u.recording.recording_id.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let rec = &unit.recording;
    let proto = data.protocol(rec.frame_rate_hz)?;
    let index = FrameIndex::new(rec);
    let outcome = assess_to_files(
        rec,
        &index,
        &proto,
        args.ego,
        args.frame,
        &mut predictor,
        &run_dir,
        &risk_config,
        args.samples,
        args.seed,
        &args.out,
    )?;
    let (result, stem) = (&outcome.json, &outcome.stem);
    let ps = &outcome.scene;
    let recommended = &outcome.recommended;
    let ego_id = rec.tracks[ps.ego].track_id;
    let (predict_ms, risk_ms, uncertain_ms) = outcome.timing_ms;
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{result}")?;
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

/// What one assessment produced.
pub struct Outcome {
    /// The `--json` object (also written next to the figure).
    pub json: serde_json::Value,
    /// The figure's path without extension (`.png`, `.svg`, `.json` beside it).
    pub stem: PathBuf,
    pub scene: PredictedScene,
    pub recommended: trajrisk_risk::CandidateRisk,
    /// Prediction, mean-mode risk and uncertainty-aware risk, ms.
    pub timing_ms: (f64, f64, f64),
}

/// Predicts and assesses the scene of `ego_id` at `frame` and writes its figure and JSON into
/// `out_dir`.
#[allow(clippy::too_many_arguments)]
pub fn assess_to_files(
    rec: &trajrisk_core::Recording,
    index: &FrameIndex,
    proto: &trajrisk_data::config::FrameProtocol,
    ego_id: i64,
    frame: i64,
    predictor: &mut Predictor,
    run_dir: &Path,
    risk_config: &RiskConfig,
    samples: usize,
    seed: u64,
    out_dir: &Path,
) -> Result<Outcome> {
    let t = Instant::now();
    let ps = predict_scene(
        rec,
        index,
        proto,
        ego_id,
        frame,
        predictor,
        SceneOptions::default(),
    )?;
    let predict_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let mean = assess(&ps.scene, risk_config).context("assessing the scene")?;
    let risk_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let uncertain = (samples > 0)
        .then(|| assess_uncertain(&ps, &mean, risk_config, samples, seed))
        .transpose()?;
    let uncertain_ms = t.elapsed().as_secs_f64() * 1e3;

    // Prediction errors against the ground truth.
    let vehicles: Vec<serde_json::Value> = ps
        .others
        .iter()
        .zip(&ps.predictions)
        .map(|(&k, p)| {
            let truth = ground_truth(rec, proto, k, ps.frame);
            let errors = p.as_ref().and_then(|p| max_errors_m(p, &truth));
            json!({
                "id": rec.tracks[k].track_id,
                "predicted_by": if p.is_some() { "model" } else { "constant_velocity" },
                "max_long_error_m": errors.map(|e| e.0),
                "max_lat_error_m": errors.map(|e| e.1),
            })
        })
        .collect();
    let recommended = mean.recommended();
    let candidates: Vec<serde_json::Value> = mean
        .candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let u = uncertain.as_ref().map(|u| &u.candidates[i]);
            json!({
                "lateral": c.lateral,
                "accel_mps2": (c.accel_mps2 * 1e9).round() / 1e9,
                "max_risk": c.max_risk,
                "expected_max_risk": u.map(|u| u.expected_max_risk),
                "collision_probability": u.map(|u| u.collision_probability),
            })
        })
        .collect();
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let stem = out_dir.join(format!(
        "assess_{}_{}_{}",
        rec.recording_id, ego_id, ps.frame
    ));
    let figure = figure(rec, proto, &ps, &mean, uncertain.as_ref(), run_dir);
    write_scene_figure(&stem, &figure)?;
    let result = json!({
        "recording": rec.recording_id,
        "ego_id": rec.tracks[ps.ego].track_id,
        "frame": ps.frame,
        "model": run_dir.display().to_string(),
        "vehicles": vehicles,
        "risk": {
            "recommended": {
                "lateral": recommended.lateral,
                "accel_mps2": (recommended.accel_mps2 * 1e9).round() / 1e9,
                "max_risk": recommended.max_risk,
            },
            "samples": uncertain.as_ref().map_or(0, |u| u.samples),
            "candidates": candidates,
        },
        "figure": stem.with_extension("png").display().to_string(),
        "timing_ms": { "predict": predict_ms, "risk_mean": risk_ms, "risk_uncertain": uncertain_ms },
    });
    let json_path = stem.with_extension("json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&result)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    Ok(Outcome {
        json: result,
        stem,
        recommended: recommended.clone(),
        scene: ps,
        timing_ms: (predict_ms, risk_ms, uncertain_ms),
    })
}

/// The figure's data: positions relative to the ego at t0.
fn figure<'a>(
    rec: &trajrisk_core::Recording,
    proto: &trajrisk_data::config::FrameProtocol,
    ps: &PredictedScene,
    mean: &'a trajrisk_risk::Assessment,
    uncertain: Option<&'a UncertainAssessment>,
    run_dir: &Path,
) -> SceneFigure<'a> {
    let ego_track = &rec.tracks[ps.ego];
    let x0 = ego_track.state_at(ps.frame).map_or(0.0, |s| s.x_m);
    let hist_frames: Vec<i64> = (0..proto.history_len())
        .map(|h| ps.frame - (proto.history_steps - h) as i64 * proto.step_frames)
        .collect();
    let step_s = proto.step_frames as f64 / rec.frame_rate_hz;
    let series = |k: usize, prediction: Option<&trajrisk_core::Prediction>, label: String| {
        let t = &rec.tracks[k];
        VehicleSeries {
            label,
            history_vx_mps: hist_frames
                .iter()
                .map(|&f| t.state_at(f).map(|s| s.vx_mps))
                .collect(),
            history_xy_m: hist_frames
                .iter()
                .map(|&f| t.state_at(f).map(|s| [s.x_m - x0, s.y_m]))
                .collect(),
            truth_xy_m: ground_truth(rec, proto, k, ps.frame)
                .into_iter()
                .map(|p| p.map(|p| [p[0] - x0, p[1]]))
                .collect(),
            prediction: prediction.map(|p| p.translated(-x0, 0.0)),
        }
    };
    let ego = series(ps.ego, None, format!("ego {}", ego_track.track_id));
    let others = ps
        .others
        .iter()
        .zip(&ps.predictions)
        .filter(|(k, _)| {
            // Keep the trajectory panel readable: vehicles within 120 m of the ego.
            rec.tracks[**k]
                .state_at(ps.frame)
                .is_some_and(|s| (s.x_m - x0).abs() <= 120.0)
        })
        .map(|(&k, p)| {
            let tag = if p.is_some() { "" } else { " (CV)" };
            series(k, p.as_ref(), format!("{}{tag}", rec.tracks[k].track_id))
        })
        .collect();
    // (c) lane keeping; (d) the lane change whose best candidate is safest.
    let keep = mean
        .maps
        .iter()
        .position(|m| m.lateral == Lateral::Keep)
        .unwrap_or(0);
    let best_of = |m: usize| {
        mean.candidates
            .iter()
            .filter(|c| c.lateral == mean.maps[m].lateral)
            .map(|c| c.max_risk)
            .fold(f64::INFINITY, f64::min)
    };
    let change = (0..mean.maps.len())
        .filter(|&m| m != keep)
        .min_by(|&a, &b| best_of(a).total_cmp(&best_of(b)))
        .unwrap_or(keep);
    let title = |m: usize, what: &str| {
        let map = &mean.maps[m];
        let name = match map.lateral {
            Lateral::Keep => "lane keeping",
            Lateral::Left => "left lane change",
            Lateral::Right => "right lane change",
        };
        format!("{what} under {name} (y → {:.1} m)", map.target_y_m)
    };
    let difference = uncertain.map(|u| {
        [keep, change].map(|m| MapPanel {
            title: title(
                m,
                if m == keep {
                    "(e) E[risk] − mean risk"
                } else {
                    "(f) E[risk] − mean risk"
                },
            ),
            values: u.expected_maps[m]
                .iter()
                .zip(&mean.maps[m].risk)
                .map(|(e, r)| e - r)
                .collect(),
        })
    });
    let carriageway = rec.carriageways.get(ego_track.carriageway);
    SceneFigure {
        title: format!(
            "Recording {}, ego {}, t0 = frame {} ({} s step; model: {}; recommended: {} at {:+.1} m/s²)",
            rec.recording_id,
            ego_track.track_id,
            ps.frame,
            step_s,
            run_dir.display(),
            mean.recommended().lateral.as_str(),
            mean.recommended().accel_mps2
        ),
        history_t_s: (0..proto.history_len())
            .map(|h| -((proto.history_steps - h) as f64) * step_s)
            .collect(),
        ego,
        others,
        markings_y_m: carriageway
            .map(|c| c.markings_y_m.clone())
            .unwrap_or_default(),
        lane_centres_y_m: carriageway
            .map(|c| c.lane_centres_y_m.clone())
            .unwrap_or_default(),
        time_s: &mean.time_s,
        accel_mps2: &mean.accel_mps2,
        risk: [
            MapPanel {
                title: title(keep, "(c) risk"),
                values: mean.maps[keep].risk.clone(),
            },
            MapPanel {
                title: title(change, "(d) risk"),
                values: mean.maps[change].risk.clone(),
            },
        ],
        difference,
    }
}
