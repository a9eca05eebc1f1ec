//! One scene from a recording, end to end: the ego's local context at t0, every surrounding
//! vehicle predicted in one batched call, the risk scene, and the risk maps in the paper's mean
//! mode and in the uncertainty-aware mode.
//!
//! Uncertainty-aware mode: the predicted per-step laws (and a multimodal predictor's modes)
//! are drawn and assessed by [`trajrisk_risk::assess_uncertain`] (see there and
//! ARCHITECTURE.md), which also makes the decision over the draws' probability of contact.
//! Vehicles without a prediction (less than a full history) keep their constant-velocity
//! motion.

use trajrisk_core::scene::{Scene, SceneEgo, SceneMode, SceneVehicle};
use trajrisk_core::{Prediction, RecordedTrack, Recording, TimeProtocol, VehicleState};
use trajrisk_data::config::FrameProtocol;
use trajrisk_data::context::{local_context, target_samples};
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::inputs::SampleArrays;
pub use trajrisk_model::predictor::ModePrediction;
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::{Assessment, RiskConfig, RiskError};
pub use trajrisk_risk::{UncertainAssessment, UncertainCandidate};

/// Which vehicles around the ego a scene holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneOptions {
    /// Longitudinal reach of the local context beyond the 11 lane-adjacency slots, m.
    pub radius_m: f64,
    /// At most this many other vehicles (the slots first, then the nearest).
    pub max_others: usize,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            radius_m: 100.0,
            max_others: usize::MAX,
        }
    }
}

/// Why a scene could not be assessed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Context(#[from] trajrisk_data::context::ContextError),
    #[error("predicting the surrounding vehicles: {0}")]
    Model(#[from] trajrisk_model::error::ModelError),
    #[error(transparent)]
    Risk(#[from] RiskError),
    /// The scene is sampled on another time protocol than the model was trained on.
    #[error("the scene's samples do not fit the model")]
    Protocol(#[from] trajrisk_core::ProtocolMismatch),
}

/// A scene with the predictions that went into it.
#[derive(Debug, Clone)]
pub struct PredictedScene {
    /// Native frame of t0.
    pub frame: i64,
    /// Track index of the ego.
    pub ego: usize,
    /// Track indices of the other vehicles, in scene order.
    pub others: Vec<usize>,
    /// Per other vehicle: its prediction in the road frame, or `None` (no full history:
    /// constant velocity).
    pub predictions: Vec<Option<Prediction>>,
    /// Per other vehicle, with a predictor of manoeuvre modes: its modes at least
    /// [`MIN_SCENE_MODE_PROBABILITY`] probable and its most probable one, in the road frame
    /// with their probabilities (`None` without a prediction; empty without modes).
    pub modes: Vec<Option<ModePrediction>>,
    /// The risk scene (predicted means of the predicted vehicles; with modes, their modes).
    pub scene: Scene,
}

/// Modes less probable than this are left out of a scene (the others renormalised): each
/// would cost the risk engine at least one draw per candidate for a weight of at most 0.001
/// in any probability of contact.
pub const MIN_SCENE_MODE_PROBABILITY: f64 = 1e-3;

/// Builds and predicts the scene of `ego_id` at `frame`.
pub fn predict_scene(
    rec: &Recording,
    index: &FrameIndex,
    proto: &FrameProtocol,
    ego_id: i64,
    frame: i64,
    predictor: &mut Predictor,
    options: SceneOptions,
) -> Result<PredictedScene, PipelineError> {
    // The scene's time protocol must be the model's, whether or not a vehicle gets predicted.
    let step_s = proto.step_frames as f64 / rec.frame_rate_hz;
    let protocol = TimeProtocol {
        step_s,
        history_len: proto.history_len,
        future_len: proto.future_len,
    };
    predictor.config.model.protocol().check_data(&protocol)?;
    let mut ctx = local_context(rec, index, ego_id, frame, options.radius_m)?;
    ctx.others.truncate(options.max_others);
    ctx.slots.truncate(options.max_others);
    let (buffers, has) = target_samples(rec, index, proto, &ctx.others, frame);
    let (predicted, modal) = if buffers.is_empty() {
        (Vec::new(), Vec::new())
    } else if predictor.modes() > 1 {
        // The scene keeps only the probable modes: the decoder runs over those alone.
        let modal = predictor.predict_probable_modes(
            &SampleArrays::from_buffers(&buffers, step_s),
            MIN_SCENE_MODE_PROBABILITY,
        )?;
        let best = modal
            .iter()
            .map(|m| m.modes[m.most_probable()].clone())
            .collect();
        (best, modal)
    } else {
        (predictor.predict_buffers(&buffers, step_s)?, Vec::new())
    };
    let (mut predicted, mut modal) = (predicted.into_iter(), modal.into_iter());
    let mut predictions = Vec::with_capacity(ctx.others.len());
    let mut modes = Vec::with_capacity(ctx.others.len());
    let mut others = Vec::with_capacity(ctx.others.len());
    for ((&k, &has), &slot) in ctx.others.iter().zip(&has).zip(&ctx.slots) {
        let track = &rec.tracks[k];
        let Some(s) = track.state_at(frame) else {
            continue;
        };
        // Predictions are in the target's frame at t0: shift them to the road frame.
        let prediction =
            if has { predicted.next() } else { None }.map(|p| p.translated(s.x_m, s.y_m));
        let mode = if has { modal.next() } else { None }.map(|m| ModePrediction {
            probability: m.probability,
            modes: m.modes.iter().map(|p| p.translated(s.x_m, s.y_m)).collect(),
        });
        let mut vehicle = scene_vehicle(track, s, slot, prediction.as_ref());
        if let Some(m) = &mode {
            vehicle.predicted = None;
            vehicle.modes = Some(scene_modes(m));
        }
        others.push(vehicle);
        predictions.push(prediction);
        modes.push(mode);
    }
    let scene = scene_around(rec, ctx.ego, frame, proto, step_s, others);
    Ok(PredictedScene {
        frame,
        ego: ctx.ego,
        others: ctx.others,
        predictions,
        modes,
        scene,
    })
}

/// A vehicle's modes as the risk scene holds them: path and per-step law of every mode at
/// least [`MIN_SCENE_MODE_PROBABILITY`] probable, the probabilities renormalised to 1.
pub fn scene_modes(m: &ModePrediction) -> Vec<SceneMode> {
    // The most probable mode is always kept: the probabilities sum to 1, so it is at least
    // 1/6, far above the threshold.
    let kept: Vec<usize> = (0..m.probability.len())
        .filter(|&i| m.probability[i] >= MIN_SCENE_MODE_PROBABILITY)
        .collect();
    let total: f64 = kept.iter().map(|&i| m.probability[i]).sum();
    kept.iter()
        .map(|&i| SceneMode::from_prediction(m.probability[i] / total, &m.modes[i]))
        .collect()
}

/// Another vehicle of a scene: its state at t0, its box, its slot around the ego and its
/// prediction's means (already in the road frame), as every scene of a recording is built.
pub fn scene_vehicle(
    track: &RecordedTrack,
    state: &VehicleState,
    slot: Option<&str>,
    prediction: Option<&Prediction>,
) -> SceneVehicle {
    SceneVehicle {
        id: track.track_id.max(0) as u64,
        state: *state,
        length_m: Some(track.size.length_m),
        width_m: Some(track.size.width_m),
        slot: slot.map(str::to_owned),
        predicted: prediction.map(Prediction::means_m),
        modes: None,
    }
}

/// The scene of the ego (track index `ego`) at `frame` with `others`: the protocol's horizon,
/// the ego's state and box, the lane centres of its carriageway.
pub fn scene_around(
    rec: &Recording,
    ego: usize,
    frame: i64,
    proto: &FrameProtocol,
    step_s: f64,
    others: Vec<SceneVehicle>,
) -> Scene {
    let ego_track = &rec.tracks[ego];
    let e = ego_track.state_at(frame).copied().unwrap_or_default();
    let lanes = rec
        .carriageways
        .get(ego_track.carriageway)
        .map(|c| c.lane_centres_y_m.clone())
        .filter(|l| !l.is_empty());
    Scene {
        horizon_s: proto.future_len as f64 * step_s,
        step_s,
        lanes_y_m: lanes,
        ego: SceneEgo {
            state: e,
            length_m: Some(ego_track.size.length_m),
            width_m: Some(ego_track.size.width_m),
        },
        others,
    }
}

/// Assesses `k` draws of every vehicle's predicted law (and modes) in the layout of `mean`
/// (the mean assessment of `ps.scene`), and decides `mean` again over the draws' probability
/// of contact ([`trajrisk_risk::assess_uncertain`]).
pub fn assess_uncertain(
    ps: &PredictedScene,
    mean: &mut Assessment,
    config: &RiskConfig,
    k: usize,
    seed: u64,
) -> Result<UncertainAssessment, PipelineError> {
    Ok(trajrisk_risk::assess_uncertain(
        &ps.scene,
        &ps.predictions,
        mean,
        config,
        k,
        seed,
    )?)
}

/// Ground truth of a vehicle over the horizon: road-frame positions at t0 + k step, `None`
/// where its track ends.
pub fn ground_truth(
    rec: &Recording,
    proto: &FrameProtocol,
    track: usize,
    frame: i64,
) -> Vec<Option<[f64; 2]>> {
    let t = &rec.tracks[track];
    (1..=proto.future_len as i64)
        .map(|k| {
            t.state_at(frame + k * proto.step_frames)
                .map(|s| [s.x_m, s.y_m])
        })
        .collect()
}

/// Largest longitudinal and lateral error of a prediction against the ground truth, m (the
/// paper's figures of merit for a scene), over the steps where the truth exists.
pub fn max_errors_m(p: &Prediction, truth: &[Option<[f64; 2]>]) -> Option<(f64, f64)> {
    let mut out: Option<(f64, f64)> = None;
    for (g, t) in p.steps.iter().zip(truth) {
        if let Some(t) = t {
            let (ex, ey) = ((g.mu_x_m - t[0]).abs(), (g.mu_y_m - t[1]).abs());
            out = Some(out.map_or((ex, ey), |(a, b)| (a.max(ex), b.max(ey))));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajrisk_core::Gaussian2;

    fn prediction() -> Prediction {
        Prediction::gaussian(
            0.2,
            (1..=25)
                .map(|k| Gaussian2 {
                    mu_x_m: 6.0 * k as f64,
                    mu_y_m: 2.0,
                    sigma_x_m: 0.1 * k as f64,
                    sigma_y_m: 0.02 * k as f64,
                    rho: 0.5,
                })
                .collect(),
        )
    }

    #[test]
    fn max_errors_skip_missing_truth() {
        let p = prediction();
        let mut truth: Vec<Option<[f64; 2]>> = p
            .steps
            .iter()
            .map(|g| Some([g.mu_x_m + 0.5, g.mu_y_m - 0.1]))
            .collect();
        truth[3] = Some([p.steps[3].mu_x_m - 2.0, 2.0]);
        truth[24] = None;
        let (ex, ey) = max_errors_m(&p, &truth).unwrap();
        assert!((ex - 2.0).abs() < 1e-12 && (ey - 0.1).abs() < 1e-12);
        assert_eq!(max_errors_m(&p, &[None; 25]), None);
    }
}
