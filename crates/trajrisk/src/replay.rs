//! Decisions checked against what really happened: every ego of a recording every few seconds
//! assessed as `assess` does (the predictions, with draws), then the same scene assessed with
//! every other vehicle's *recorded* future as its motion, and the recommended candidate looked
//! up there: does it touch a vehicle that was ahead of the ego at t0, or one behind? The same
//! engine fed constant-velocity predictions gives a reference row, and every candidate's
//! predicted probability of contact is binned against how often the candidates of that bin
//! touch the recorded futures (a reliability diagram).
//!
//! What a replay cannot tell: it is open loop. The others react to the ego that really drove,
//! not to the candidate, so a candidate that brakes much harder than the recorded ego can be
//! touched from behind by a follower who, in reality, had no reason to brake; contacts with
//! vehicles ahead are the cleaner signal. A vehicle whose recording ends within the horizon
//! keeps its last recorded velocity from there (counted in `truncated_futures`).

use std::collections::BTreeMap;

use serde::Serialize;
use trajrisk_core::Recording;
use trajrisk_core::scene::Scene;
use trajrisk_data::DataConfig;
use trajrisk_data::config::FrameProtocol;
use trajrisk_data::prepare::Progress;
use trajrisk_data::read::ReadUnit;
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::{Assessment, Lateral, RiskConfig, RiskError, assess, decide_uncertain};

use rayon::prelude::*;

use crate::pipeline::{PipelineError, PredictedScene, SceneOptions, predict_scene};

/// What a replay does.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Seconds between two instants t0 of one ego.
    pub every_s: f64,
    /// Draws per vehicle of the uncertainty-aware assessment (0: the modes' paths only).
    pub samples: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Which vehicles a scene holds.
    pub scene: SceneOptions,
    /// Whether each scene's row lists every candidate (`ReplayScene::candidates`): what a
    /// decision rule is studied on without assessing again.
    pub candidates: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            every_s: 3.0,
            samples: 100,
            seed: 7,
            scene: SceneOptions::default(),
            candidates: false,
        }
    }
}

/// Upper edges of the reliability bins of P(contact) (the first bin is `[0, 0.001]`).
pub const RELIABILITY_EDGES: [f64; 9] = [0.001, 0.01, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0];

/// One replayed scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayScene {
    /// Recording id.
    pub recording: i64,
    /// Vehicle id of the ego.
    pub ego_id: i64,
    /// Native frame of t0.
    pub frame: i64,
    /// Other vehicles in the scene.
    pub vehicles: usize,
    /// The ego's recorded a_x at t0, m/s².
    pub accel_now_mps2: f64,
    /// The recommendation with the predictions.
    pub predicted: ReplayDecision,
    /// The recommendation of the engine fed constant-velocity predictions.
    pub constant_velocity: ReplayDecision,
    /// Whether some candidate is contact-free against the recorded futures.
    pub contact_free_exists: bool,
    /// Every candidate, in the assessment's order, when the replay was asked for them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub candidates: Vec<ReplayCandidate>,
}

/// One candidate of a replayed scene: what the decision saw, and what it met in the recorded
/// futures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayCandidate {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// a_x, m/s².
    pub accel_mps2: f64,
    /// Predicted probability of contact.
    pub collision_probability: f64,
    /// Predicted probability of touching a vehicle ahead of the ego at t0.
    pub collision_probability_ahead: f64,
    /// First contact under the most probable prediction, s since t0.
    pub first_contact_s: Option<f64>,
    /// max_t Risk(t) - Risk(t0) of the assessment.
    pub risk_rise: f64,
    /// max_t Risk(t).
    pub max_risk: f64,
    /// Risk averaged over the horizon.
    pub mean_risk: f64,
    /// Whether the decision found it admissible.
    pub admissible: bool,
    /// Against the recorded futures: whether it touches a vehicle ahead of the ego at t0.
    pub touches_ahead: bool,
    /// The same for a vehicle behind (or alongside, not ahead).
    pub touches_behind: bool,
}

/// A recommendation and what it met in the recorded futures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayDecision {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// a_x, m/s².
    pub accel_mps2: f64,
    /// Whether the decision found it admissible.
    pub admissible: bool,
    /// Its predicted probability of contact.
    pub collision_probability: f64,
    /// Against the recorded futures: id of a vehicle ahead of the ego at t0 that it touches.
    pub touches_ahead: Option<u64>,
    /// The same for a vehicle behind (or alongside, not ahead).
    pub touches_behind: Option<u64>,
    /// Its first contact with the recorded futures, s since t0.
    pub first_contact_s: Option<f64>,
}

/// How often one engine's recommendations touched the recorded futures.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReplayRow {
    /// Scenes whose recommendation touches a vehicle ahead.
    pub touches_ahead: usize,
    /// Scenes whose recommendation touches a vehicle behind.
    pub touches_behind: usize,
    /// `touches_ahead` over the scenes.
    pub ahead_fraction: f64,
    /// `touches_behind` over the scenes.
    pub behind_fraction: f64,
    /// Scenes where no candidate was admissible.
    pub not_admissible: usize,
    /// Median |a_x - current a_x| of the recommendations, m/s².
    pub median_accel_change_mps2: f64,
}

/// One bin of the reliability diagram.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReliabilityBin {
    /// Lower edge of predicted P (exclusive but for the first bin).
    pub p_min: f64,
    /// Upper edge (inclusive).
    pub p_max: f64,
    /// Candidates whose predicted P falls in the bin.
    pub candidates: usize,
    /// Of them, those that touch the recorded futures.
    pub touching: usize,
    /// Their mean predicted P.
    pub mean_predicted: f64,
    /// `touching / candidates` (none for an empty bin).
    pub observed: Option<f64>,
}

/// The summary of a replay.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReplaySummary {
    /// Scenes assessed.
    pub scenes: usize,
    /// Scenes that could not be assessed, by reason.
    pub skipped: BTreeMap<String, usize>,
    /// Other vehicles whose recording ends within the horizon (extended at constant velocity).
    pub truncated_futures: usize,
    /// Scenes where some candidate is contact-free against the recorded futures.
    pub contact_free_exists: usize,
    /// The recommendations with the predictions.
    pub predicted: ReplayRow,
    /// The recommendations of the engine fed constant-velocity predictions.
    pub constant_velocity: ReplayRow,
    /// Every candidate's predicted P against contact with the recorded futures.
    pub reliability: Vec<ReliabilityBin>,
    /// Candidates with predicted P <= 0.01, and the fraction of them touching.
    pub low_p_candidates: usize,
    /// Fraction of the `low_p_candidates` that touch the recorded futures.
    pub low_p_touching_fraction: Option<f64>,
}

/// A replay's result: the summary and every scene.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Replay {
    /// Totals, rows and the reliability bins.
    pub summary: ReplaySummary,
    /// Per scene.
    pub scenes: Vec<ReplayScene>,
    /// Per candidate of every scene, (predicted P, touches the recorded futures): what the
    /// bins are made of (not serialised).
    #[serde(skip)]
    pub pairs: Vec<(f64, bool)>,
}

/// The (ego, frame) instants a replay assesses: every ego with a full history and future at
/// frames on a common grid every `every_s` seconds from the recording's first frame.
pub fn replay_instants(rec: &Recording, proto: &FrameProtocol, every_s: f64) -> Vec<(i64, i64)> {
    let every = ((every_s * rec.frame_rate_hz).round() as i64).max(1);
    let start = rec.tracks.iter().map(|t| t.first_frame).min().unwrap_or(0);
    let mut out = Vec::new();
    for t in &rec.tracks {
        let first = t.first_frame + proto.history_frames();
        let last = t.last_frame() - proto.future_frames();
        let mut f = start + (first - start).div_euclid(every) * every;
        if f < first {
            f += every;
        }
        while f <= last {
            out.push((t.track_id, f));
            f += every;
        }
    }
    out.sort_by_key(|&(id, f)| (f, id));
    out
}

/// The scene with every other vehicle moving along its recorded future (constant velocity
/// after its recording ends); returns the scene and how many futures were cut short.
fn recorded_scene(
    rec: &Recording,
    proto: &FrameProtocol,
    scene: &Scene,
    others: &[usize],
    frame: i64,
) -> (Scene, usize) {
    let mut truth = scene.clone();
    let mut truncated = 0;
    for (v, &k) in truth.others.iter_mut().zip(others) {
        let track = &rec.tracks[k];
        let mut last = (
            frame,
            [v.state.x_m, v.state.y_m],
            [v.state.vx_mps, v.state.vy_mps],
        );
        let mut cut = false;
        let path = (1..=proto.future_len as i64)
            .map(|j| {
                let f = frame + j * proto.step_frames;
                match track.state_at(f) {
                    Some(s) if !cut => {
                        last = (f, [s.x_m, s.y_m], [s.vx_mps, s.vy_mps]);
                        [s.x_m, s.y_m]
                    }
                    _ => {
                        cut = true;
                        let dt = (f - last.0) as f64 / rec.frame_rate_hz;
                        [last.1[0] + last.2[0] * dt, last.1[1] + last.2[1] * dt]
                    }
                }
            })
            .collect();
        truncated += usize::from(cut);
        v.predicted = Some(path);
        v.modes = None;
    }
    (truth, truncated)
}

/// What the recommended candidate `index` of an assessment meets in `truth` (the same
/// candidates against the recorded futures).
fn check(scene: &Scene, a: &Assessment, index: usize, truth: &Assessment) -> ReplayDecision {
    let c = &a.candidates[index];
    let t = &truth.candidates[index];
    let x_of = |id: u64| {
        scene
            .others
            .iter()
            .find(|v| v.id == id)
            .map(|v| v.state.x_m)
    };
    let ego_x = scene.ego.state.x_m;
    let mut touches_ahead = None;
    let mut touches_behind = None;
    for v in t.vehicles.iter().filter(|v| v.collides) {
        let ahead = x_of(v.id).is_some_and(|x| x > ego_x);
        let slot = if ahead {
            &mut touches_ahead
        } else {
            &mut touches_behind
        };
        slot.get_or_insert(v.id);
    }
    ReplayDecision {
        lateral: c.lateral,
        accel_mps2: c.accel_mps2,
        admissible: a.recommendation.admissible,
        collision_probability: c.collision_probability,
        touches_ahead,
        touches_behind,
        first_contact_s: t.first_contact_s,
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

fn row<'a>(scenes: impl Iterator<Item = (&'a ReplayDecision, f64)>) -> ReplayRow {
    let mut r = ReplayRow::default();
    let mut changes = Vec::new();
    let mut n = 0usize;
    for (d, accel_now) in scenes {
        n += 1;
        r.touches_ahead += usize::from(d.touches_ahead.is_some());
        r.touches_behind += usize::from(d.touches_behind.is_some());
        r.not_admissible += usize::from(!d.admissible);
        changes.push((d.accel_mps2 - accel_now).abs());
    }
    let n = n.max(1) as f64;
    r.ahead_fraction = r.touches_ahead as f64 / n;
    r.behind_fraction = r.touches_behind as f64 / n;
    r.median_accel_change_mps2 = if changes.is_empty() {
        0.0
    } else {
        median(changes)
    };
    r
}

/// The reliability bins of `(predicted P, touches)` pairs.
pub fn reliability(pairs: &[(f64, bool)]) -> Vec<ReliabilityBin> {
    let mut lo = 0.0;
    RELIABILITY_EDGES
        .iter()
        .enumerate()
        .map(|(b, &hi)| {
            // Probabilities are sums of weights: within 1e-12 of an edge is on it.
            let inside = |p: f64| (b == 0 || p > lo + 1e-12) && p <= hi + 1e-12;
            let members: Vec<&(f64, bool)> = pairs.iter().filter(|(p, _)| inside(*p)).collect();
            let n = members.len();
            let touching = members.iter().filter(|(_, t)| *t).count();
            let bin = ReliabilityBin {
                p_min: lo,
                p_max: hi,
                candidates: n,
                touching,
                mean_predicted: if n == 0 {
                    0.0
                } else {
                    members.iter().map(|(p, _)| p).sum::<f64>() / n as f64
                },
                observed: (n > 0).then(|| touching as f64 / n as f64),
            };
            lo = hi;
            bin
        })
        .collect()
}

/// Why a scene could not be assessed, as a short reason for the summary's counts.
fn reason(e: &PipelineError) -> String {
    use PipelineError as E;
    match e {
        E::Context(_) => "no local context".to_owned(),
        E::Model(_) => "prediction failed".to_owned(),
        E::Risk(_) => "risk assessment failed".to_owned(),
        E::Protocol(_) => "protocol mismatch".to_owned(),
    }
}

/// Replays one recording into `out` (scenes appended, pairs appended, skips counted);
/// `progress(done, total)` before the first instant and after each.
pub fn replay_recording(
    rec: &Recording,
    proto: &FrameProtocol,
    predictor: &mut Predictor,
    config: &RiskConfig,
    options: &ReplayOptions,
    out: &mut Replay,
    progress: &mut (dyn FnMut(usize, usize) + Send),
) {
    let index = FrameIndex::new(rec);
    let instants = replay_instants(rec, proto, options.every_s);
    let total = instants.len();
    progress(0, total);
    // The predictor runs one scene after another (it holds its buffers); the assessments, the
    // bulk of the work, run side by side.
    let mut predicted = Vec::with_capacity(total);
    for &(ego_id, frame) in &instants {
        predicted.push(predict_scene(
            rec,
            &index,
            proto,
            ego_id,
            frame,
            predictor,
            options.scene,
        ));
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let progress = std::sync::Mutex::new(progress);
    let results: Vec<Result<Instant, PipelineError>> = predicted
        .into_par_iter()
        .zip(instants.par_iter())
        .map(|(ps, &(ego_id, frame))| {
            let result =
                ps.and_then(|ps| replay_instant(rec, proto, &ps, ego_id, frame, config, options));
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if let Ok(mut p) = progress.lock() {
                p(n, total);
            }
            result
        })
        .collect();
    for result in results {
        match result {
            Ok(i) => {
                out.summary.truncated_futures += i.truncated;
                out.scenes.push(i.scene);
                out.pairs.extend(i.pairs);
            }
            Err(e) => *out.summary.skipped.entry(reason(&e)).or_default() += 1,
        }
    }
}

/// One replayed instant: the scene's row, every candidate's (predicted P, touches the recorded
/// futures), and how many futures were cut short.
struct Instant {
    scene: ReplayScene,
    pairs: Vec<(f64, bool)>,
    truncated: usize,
}

/// Assesses the predicted scene `ps` of `ego_id` at `frame` with its predictions, with the
/// recorded futures and with constant velocity.
fn replay_instant(
    rec: &Recording,
    proto: &FrameProtocol,
    ps: &PredictedScene,
    ego_id: i64,
    frame: i64,
    config: &RiskConfig,
    options: &ReplayOptions,
) -> Result<Instant, PipelineError> {
    let mut mean = assess(&ps.scene, config)?;
    if options.samples > 0 {
        decide_uncertain(
            &ps.scene,
            &ps.predictions,
            &mut mean,
            config,
            options.samples,
            options.seed,
        )?;
    }
    let (truth_scene, truncated) = recorded_scene(rec, proto, &ps.scene, &ps.others, frame);
    let truth = assess(&truth_scene, config)?;
    let mut cv_scene = ps.scene.clone();
    for v in &mut cv_scene.others {
        v.predicted = None;
        v.modes = None;
    }
    let cv = assess(&cv_scene, config)?;
    let pairs = mean
        .candidates
        .iter()
        .zip(&truth.candidates)
        .map(|(c, t)| (c.collision_probability, t.first_contact_s.is_some()))
        .collect();
    let candidates = if options.candidates {
        mean.candidates
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let d = check(&ps.scene, &mean, i, &truth);
                ReplayCandidate {
                    lateral: c.lateral,
                    accel_mps2: c.accel_mps2,
                    collision_probability: c.collision_probability,
                    collision_probability_ahead: c.collision_probability_ahead,
                    first_contact_s: c.first_contact_s,
                    risk_rise: c.risk_rise,
                    max_risk: c.max_risk,
                    mean_risk: c.mean_risk,
                    admissible: c.admissible,
                    touches_ahead: d.touches_ahead.is_some(),
                    touches_behind: d.touches_behind.is_some(),
                }
            })
            .collect()
    } else {
        Vec::new()
    };
    let scene = ReplayScene {
        recording: rec.recording_id,
        ego_id,
        frame,
        vehicles: ps.scene.others.len(),
        accel_now_mps2: ps.scene.ego.state.ax_mps2,
        predicted: check(&ps.scene, &mean, mean.recommended, &truth),
        constant_velocity: check(&ps.scene, &cv, cv.recommended, &truth),
        contact_free_exists: truth.candidates.iter().any(|c| c.first_contact_s.is_none()),
        candidates,
    };
    Ok(Instant {
        scene,
        pairs,
        truncated,
    })
}

/// Replays every recording of `units` (read with `data`, the model's own data configuration)
/// with `predictor`, reporting each recording as a stage of `progress`; the summary filled.
/// An error when no scene could be replayed (nothing with a full history and future).
pub fn replay(
    units: &[ReadUnit],
    data: &DataConfig,
    predictor: &mut Predictor,
    config: &RiskConfig,
    options: &ReplayOptions,
    progress: &dyn Progress,
) -> Result<Replay, ReplayError> {
    config.validate().map_err(RiskError::from)?;
    if !(options.every_s.is_finite() && options.every_s > 0.0) {
        return Err(ReplayError::Every(options.every_s));
    }
    let mut out = Replay::default();
    for unit in units {
        let proto = unit.protocol(data)?;
        let name = format!("replay {}", unit.recording.recording_id);
        replay_recording(
            &unit.recording,
            &proto,
            predictor,
            config,
            options,
            &mut out,
            &mut |done, total| {
                if done == 0 {
                    progress.stage(&name, total as u64);
                } else {
                    progress.advance(1);
                }
            },
        );
    }
    out.summarise();
    if out.summary.scenes == 0 {
        return Err(ReplayError::Empty {
            skipped: out.summary.skipped.values().sum(),
        });
    }
    Ok(out)
}

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The instants' spacing is not a positive number of seconds.
    #[error("every_s must be a positive number of seconds, got {0}")]
    Every(f64),
    /// The risk configuration is out of range.
    #[error(transparent)]
    Risk(#[from] RiskError),
    /// The recordings' protocol cannot be laid out.
    #[error(transparent)]
    Data(#[from] trajrisk_data::DataError),
    /// No ego has a full history and future at any instant.
    #[error(
        "no scene to replay: no ego has a full history and future in the input ({skipped} instants could not be assessed)"
    )]
    Empty {
        /// Instants that could not be assessed.
        skipped: usize,
    },
}

impl Replay {
    /// Fills the summary from the scenes and pairs gathered so far.
    pub fn summarise(&mut self) {
        let s = &mut self.summary;
        s.scenes = self.scenes.len();
        s.contact_free_exists = self.scenes.iter().filter(|r| r.contact_free_exists).count();
        s.predicted = row(self.scenes.iter().map(|r| (&r.predicted, r.accel_now_mps2)));
        s.constant_velocity = row(self
            .scenes
            .iter()
            .map(|r| (&r.constant_velocity, r.accel_now_mps2)));
        s.reliability = reliability(&self.pairs);
        let low: Vec<bool> = self
            .pairs
            .iter()
            .filter(|(p, _)| *p <= 0.01 + 1e-12)
            .map(|(_, t)| *t)
            .collect();
        s.low_p_candidates = low.len();
        s.low_p_touching_fraction =
            (!low.is_empty()).then(|| low.iter().filter(|t| **t).count() as f64 / low.len() as f64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajrisk_core::VehicleState;
    use trajrisk_core::scene::{SceneEgo, SceneVehicle};

    #[test]
    fn reliability_bins_partition_the_pairs_at_their_edges() {
        let pairs = [
            (0.0, false),
            (0.001, true),
            (0.01 + 1e-15, false), // a sum of weights a rounding above 0.01 is 0.01
            (0.03, true),
            (0.5, true),
            (1.0, true),
        ];
        let bins = reliability(&pairs);
        let counts: Vec<usize> = bins.iter().map(|b| b.candidates).collect();
        assert_eq!(counts, [2, 1, 1, 0, 0, 0, 1, 0, 1]);
        assert_eq!(bins[0].observed, Some(0.5));
        assert_eq!(bins[3].observed, None);
        assert_eq!(counts.iter().sum::<usize>(), pairs.len());
    }

    fn vehicle(id: u64, x_m: f64, vx_mps: f64) -> SceneVehicle {
        SceneVehicle {
            id,
            state: VehicleState {
                x_m,
                y_m: 6.0,
                vx_mps,
                ..VehicleState::default()
            },
            length_m: Some(5.0),
            width_m: Some(2.0),
            slot: None,
            predicted: None,
            modes: None,
        }
    }

    #[test]
    fn touches_are_told_apart_by_where_the_vehicle_was_at_t0() {
        // The ego at 30 m/s between a stopped car 40 m ahead and a car 20 m behind at 40 m/s,
        // all in one lane: at constant speed (a_x = 0) it reaches the stopped car after
        // (40 - 5) / 30 = 1.17 s and is caught from behind after (20 - 5) / 10 = 1.5 s.
        let scene = Scene {
            horizon_s: 5.0,
            step_s: 0.2,
            lanes_y_m: Some(vec![6.0]),
            ego: SceneEgo {
                state: VehicleState {
                    y_m: 6.0,
                    vx_mps: 30.0,
                    ..VehicleState::default()
                },
                length_m: Some(5.0),
                width_m: Some(2.0),
            },
            others: vec![vehicle(1, 40.0, 0.0), vehicle(2, -20.0, 40.0)],
        };
        let a = assess(&scene, &RiskConfig::default()).unwrap();
        let i = a
            .candidates
            .iter()
            .position(|c| c.accel_mps2 == 0.0)
            .unwrap();
        let d = check(&scene, &a, i, &a);
        assert_eq!((d.touches_ahead, d.touches_behind), (Some(1), Some(2)));
        assert!((d.first_contact_s.unwrap() - 35.0 / 30.0).abs() < 2e-3);
    }
}
