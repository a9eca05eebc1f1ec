//! One recorded scene predicted, assessed and written (figure and JSON): what `assess` does
//! for its one scene and `demo` for each scene it finds. The JSON is the application layer's
//! view ([`trajrisk::view::AssessJson`]); the figure is drawn here.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use trajrisk::decision::DecisionJson;
use trajrisk::pipeline::{
    PredictedScene, SceneOptions, assess_uncertain, ground_truth, max_errors_m, predict_scene,
};
use trajrisk::view::{AssessJson, CandidateJson, RiskJson, TimingJson, VehicleJson};
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::{RiskConfig, assess};

use crate::figures::scene::{scene_figure, write_scene_figure};

/// What one assessment produced.
#[derive(Debug)]
pub struct Outcome {
    /// The `--json` object (also written next to the figure).
    pub result: AssessJson,
    /// The figure's path without extension (`.png`, `.svg`, `.json` beside it).
    pub stem: PathBuf,
    /// The predicted scene.
    pub scene: PredictedScene,
    /// The recommended candidate of the mean mode.
    pub recommended: trajrisk_risk::CandidateRisk,
    /// The decision of the mean mode (recommendation, reason, optional behaviours).
    pub decision: DecisionJson,
    /// Prediction, mean-mode risk and uncertainty-aware risk, ms.
    pub timing_ms: (f64, f64, f64),
}

/// The recorded instant to assess: a recording with its frame index and protocol, the ego's
/// vehicle id and the frame of t0.
#[derive(Debug, Clone, Copy)]
pub struct RecordedInstant<'a> {
    /// The recording.
    pub rec: &'a trajrisk_core::Recording,
    /// Its frame index.
    pub index: &'a FrameIndex,
    /// Its frame protocol (the model's time protocol in its frames).
    pub proto: &'a trajrisk_data::config::FrameProtocol,
    /// Vehicle id of the ego.
    pub ego_id: i64,
    /// Native frame of t0.
    pub frame: i64,
}

/// What the scene is assessed with: the predictor and the label it is named by, the risk
/// configuration, and the draws of the uncertainty-aware assessment (0: none) with their seed.
#[derive(Debug)]
pub struct Assessor<'a> {
    /// The predictor of the other vehicles.
    pub predictor: &'a mut Predictor,
    /// The model's label in the figure and the JSON.
    pub model_label: &'a str,
    /// The risk configuration.
    pub risk: &'a RiskConfig,
    /// Draws per vehicle of the uncertainty-aware assessment (0: the mean mode only).
    pub samples: usize,
    /// Seed of the draws.
    pub seed: u64,
}

/// Predicts and assesses the scene of `at` with `with` and writes its figure and JSON into
/// `out_dir`.
pub fn assess_to_files(
    at: RecordedInstant<'_>,
    with: Assessor<'_>,
    out_dir: &Path,
) -> Result<Outcome> {
    let RecordedInstant {
        rec,
        index,
        proto,
        ego_id,
        frame,
    } = at;
    let Assessor {
        predictor,
        model_label,
        risk: risk_config,
        samples,
        seed,
    } = with;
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
    let mut mean = assess(&ps.scene, risk_config).context("assessing the scene")?;
    let risk_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let uncertain = (samples > 0)
        .then(|| assess_uncertain(&ps, &mut mean, risk_config, samples, seed))
        .transpose()?;
    let uncertain_ms = t.elapsed().as_secs_f64() * 1e3;

    // Prediction errors against the ground truth.
    let vehicles: Vec<VehicleJson> = ps
        .others
        .iter()
        .zip(&ps.predictions)
        .map(|(&k, p)| {
            let truth = ground_truth(rec, proto, k, ps.frame);
            let errors = p.as_ref().and_then(|p| max_errors_m(p, &truth));
            VehicleJson {
                id: rec.tracks[k].track_id,
                predicted_by: if p.is_some() {
                    "model"
                } else {
                    "constant_velocity"
                },
                max_long_error_m: errors.map(|e| e.0),
                max_lat_error_m: errors.map(|e| e.1),
            }
        })
        .collect();
    let recommended = mean.recommended();
    let decision = DecisionJson::new(&mean, risk_config);
    let candidates = CandidateJson::all(&mean, uncertain.as_ref());
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let stem = out_dir.join(format!(
        "assess_{}_{}_{}",
        rec.recording_id, ego_id, ps.frame
    ));
    let figure = scene_figure(
        rec,
        proto,
        &ps,
        &mean,
        uncertain.as_ref(),
        model_label,
        risk_config,
    );
    write_scene_figure(&stem, &figure)?;
    let result = AssessJson {
        recording: rec.recording_id,
        ego_id: rec.tracks[ps.ego].track_id,
        frame: ps.frame,
        model: model_label.to_owned(),
        vehicles,
        risk: RiskJson {
            decision: decision.clone(),
            samples: uncertain.as_ref().map_or(0, |u| u.samples),
            candidates,
        },
        figure: stem.with_extension("png").display().to_string(),
        timing_ms: TimingJson {
            predict: predict_ms,
            risk_mean: risk_ms,
            risk_uncertain: uncertain_ms,
        },
    };
    let json_path = stem.with_extension("json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&result)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    Ok(Outcome {
        result,
        stem,
        recommended: recommended.clone(),
        decision,
        scene: ps,
        timing_ms: (predict_ms, risk_ms, uncertain_ms),
    })
}
