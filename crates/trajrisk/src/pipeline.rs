//! One scene from a recording, end to end: the ego's local context at t0, every surrounding
//! vehicle predicted in one batched call, the risk scene, and the risk maps in the paper's mean
//! mode and in the uncertainty-aware mode.
//!
//! Uncertainty-aware mode: K trajectories per vehicle are drawn from the predicted per-step
//! laws with one radius quantile and one direction per trajectory ([`Prediction::sample`]:
//! `p_k = mu_k + L_k sqrt(r_k) (cos a, sin a)`, `L_k` the Cholesky factor of step k's scale
//! matrix, `r_k` the same quantile of step k's radius law; for a Gaussian this is one
//! standard-normal pair per trajectory, for the calibrated Student t a heavier-tailed radius).
//! Every step's marginal is exactly the predicted law, and each drawn trajectory is as smooth
//! as the mean and the spread (prediction errors of one vehicle are strongly correlated over
//! the horizon: a wrong speed or a missed lane change, not per-step jitter, which would make
//! the splines and TTC meaningless). Every
//! draw is assessed with the same risk function; vehicles are drawn independently, so the
//! expected union risk is `1 - Π_i E[1 - risk_i(t)]` (its peak is not an expected maximum;
//! E[max_t Risk(t)] is averaged over the sampled scenes) and the collision probability of a
//! candidate `1 - Π_i (1 - P_i)`, `P_i` the fraction of vehicle i's draws that touch the ego
//! within the horizon (`trajrisk_risk::assess_expected`). Vehicles without a prediction (less
//! than a full history) keep their constant-velocity motion.

use rand::{RngExt, SeedableRng};
use serde::Serialize;
use trajrisk_core::scene::{Scene, SceneEgo, SceneVehicle};
use trajrisk_core::{Prediction, Recording, TimeProtocol};
use trajrisk_data::config::FrameProtocol;
use trajrisk_data::context::{local_context, target_samples};
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::{Assessment, Lateral, RiskConfig, RiskError, assess_expected};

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
    /// The risk scene (predicted means of the predicted vehicles).
    pub scene: Scene,
}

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
    let mut predicted = if buffers.is_empty() {
        Vec::new()
    } else {
        predictor.predict_buffers(&buffers, step_s)?
    }
    .into_iter();
    let mut predictions = Vec::with_capacity(ctx.others.len());
    let mut others = Vec::with_capacity(ctx.others.len());
    for ((&k, &has), &slot) in ctx.others.iter().zip(&has).zip(&ctx.slots) {
        let track = &rec.tracks[k];
        let Some(s) = track.state_at(frame) else {
            continue;
        };
        // Predictions are in the target's frame at t0: shift them to the road frame.
        let prediction =
            if has { predicted.next() } else { None }.map(|p| p.translated(s.x_m, s.y_m));
        others.push(SceneVehicle {
            id: track.track_id.max(0) as u64,
            x_m: s.x_m,
            y_m: s.y_m,
            vx_mps: s.vx_mps,
            vy_mps: s.vy_mps,
            ax_mps2: s.ax_mps2,
            ay_mps2: s.ay_mps2,
            length_m: Some(track.size.length_m),
            width_m: Some(track.size.width_m),
            slot: slot.map(str::to_owned),
            predicted: prediction.as_ref().map(Prediction::means_m),
            modes: None,
        });
        predictions.push(prediction);
    }
    let ego_track = &rec.tracks[ctx.ego];
    let e = ego_track.state_at(frame).copied().unwrap_or_default();
    let lanes = rec
        .carriageways
        .get(ego_track.carriageway)
        .map(|c| c.lane_centres_y_m.clone())
        .filter(|l| !l.is_empty());
    let scene = Scene {
        horizon_s: proto.future_len as f64 * step_s,
        dt_s: step_s,
        lanes_y_m: lanes,
        ego: SceneEgo {
            x_m: e.x_m,
            y_m: e.y_m,
            vx_mps: e.vx_mps,
            vy_mps: e.vy_mps,
            ax_mps2: e.ax_mps2,
            ay_mps2: e.ay_mps2,
            length_m: Some(ego_track.size.length_m),
            width_m: Some(ego_track.size.width_m),
        },
        others,
    };
    Ok(PredictedScene {
        frame,
        ego: ctx.ego,
        others: ctx.others,
        predictions,
        scene,
    })
}

/// One candidate under uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UncertainCandidate {
    pub lateral: Lateral,
    pub accel_mps2: f64,
    /// max over t of E[Risk(t)]: the peak of the expected risk (not an expected maximum).
    pub max_expected_risk: f64,
    /// E[max over t of Risk(t)]: the mean over the sampled scenes of each scene's peak.
    pub expected_max_risk: f64,
    /// P(contact within the horizon) under the sampling model (one rigid draw per vehicle
    /// trajectory, vehicles independent): `1 - prod_i (1 - P_i)`; near the lower end of what
    /// the per-step marginals allow (see ARCHITECTURE.md).
    pub collision_probability: f64,
}

/// The uncertainty-aware assessment: expected risk maps (same layout as the mean mode's) and
/// per-candidate summaries, candidates in the mean mode's order.
#[derive(Debug, Clone, PartialEq)]
pub struct UncertainAssessment {
    /// Number of sampled scenes.
    pub samples: usize,
    /// Per lateral behaviour, E[Risk(t)] row-major `[accel][time]`, as `Assessment::maps`.
    pub expected_maps: Vec<Vec<f64>>,
    pub candidates: Vec<UncertainCandidate>,
}

/// Draws one trajectory's radius survival in (0, 1) and direction in [0, 2π) (for a
/// Gaussian, the two uniforms of a Box-Muller pair).
fn draw(rng: &mut impl rand::Rng) -> (f64, f64) {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (u1, 2.0 * std::f64::consts::PI * u2)
}

/// The `k` sampled scenes of `ps` (seeded, so the assessment is reproducible).
pub fn sampled_scenes(ps: &PredictedScene, k: usize, seed: u64) -> Vec<Scene> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..k)
        .map(|_| {
            let mut scene = ps.scene.clone();
            for (v, p) in scene.others.iter_mut().zip(&ps.predictions) {
                if let Some(p) = p {
                    let (survival, angle_rad) = draw(&mut rng);
                    v.predicted = Some(p.sample(survival, angle_rad));
                }
            }
            scene
        })
        .collect()
}

/// Assesses `k` sampled scenes (see the module docs) in the mean mode's layout.
pub fn assess_uncertain(
    ps: &PredictedScene,
    mean: &Assessment,
    config: &RiskConfig,
    k: usize,
    seed: u64,
) -> Result<UncertainAssessment, PipelineError> {
    let scenes = sampled_scenes(ps, k, seed);
    let e = assess_expected(&ps.scene, &scenes, config)?;
    let candidates = mean
        .candidates
        .iter()
        .enumerate()
        .map(|(i, c)| UncertainCandidate {
            lateral: c.lateral,
            accel_mps2: c.accel_mps2,
            max_expected_risk: e.max_expected_risk[i],
            expected_max_risk: e.expected_max_risk[i],
            collision_probability: e.collision_probability[i],
        })
        .collect();
    Ok(UncertainAssessment {
        samples: e.samples,
        expected_maps: e.maps.into_iter().map(|m| m.risk).collect(),
        candidates,
    })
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
    fn sampled_trajectories_have_the_predicted_marginals() {
        let p = prediction();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let n = 20_000;
        let draws: Vec<Vec<[f64; 2]>> = (0..n)
            .map(|_| {
                let (survival, angle_rad) = draw(&mut rng);
                p.sample(survival, angle_rad)
            })
            .collect();
        for k in [0, 12, 24] {
            let g = p.steps[k];
            let mx = draws.iter().map(|d| d[k][0]).sum::<f64>() / n as f64;
            let my = draws.iter().map(|d| d[k][1]).sum::<f64>() / n as f64;
            let vx = draws.iter().map(|d| (d[k][0] - mx).powi(2)).sum::<f64>() / n as f64;
            let vy = draws.iter().map(|d| (d[k][1] - my).powi(2)).sum::<f64>() / n as f64;
            let cxy = draws
                .iter()
                .map(|d| (d[k][0] - mx) * (d[k][1] - my))
                .sum::<f64>()
                / n as f64;
            assert!((mx - g.mu_x_m).abs() < 4.0 * g.sigma_x_m / (n as f64).sqrt());
            assert!((vx.sqrt() / g.sigma_x_m - 1.0).abs() < 0.03);
            assert!((vy.sqrt() / g.sigma_y_m - 1.0).abs() < 0.03);
            let rho = cxy / (vx.sqrt() * vy.sqrt());
            assert!((rho - g.rho).abs() < 0.03, "{rho}");
        }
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
