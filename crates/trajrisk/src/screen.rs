//! Screening whole recordings: one row per vehicle per screened instant with the surrogate
//! safety measures (the same-lane gap and headways as highD defines them, the
//! constant-velocity box TTC and smallest distance) and, with a predictor, the predictive risk
//! of the candidate nearest the recorded behaviour and of the best one, as `assess` computes
//! them in its mean mode. The table goes to Parquet ([`table`]); the critical instants are
//! summarised by [`critical`].
//!
//! Instants: the frames `first + k * every` of the recording, `first` its first frame and
//! `every` the nearest whole number of frames to `every_s` (every frame for 0). Every vehicle
//! present at an instant gets a row.
//!
//! Prediction: every vehicle present at an instant with a full history is predicted once (in
//! batches of instants, the predictor being one), and every ego's scene is the scene
//! [`crate::pipeline::predict_scene`] builds (the ego needs only its state at t0; vehicles
//! without a full history keep their constant velocity), assessed by
//! [`trajrisk_risk::assess`] in the mean mode: no draws, so the probability of contact is
//! that of the risk engine, 0 or 1 from the prediction unless the scene holds modes.
//! Scenes are assessed in parallel.

pub mod critical;
pub mod measures;
pub mod table;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;
use trajrisk_core::scene::Scene;
use trajrisk_core::{Prediction, Recording, TimeProtocol, VehicleState};
use trajrisk_data::DataConfig;
use trajrisk_data::config::FrameProtocol;
use trajrisk_data::context::{local_context, target_samples};
use trajrisk_data::neighbours::{self, Placed, Slot};
use trajrisk_data::prepare::Progress;
use trajrisk_data::read::{Format, ReadUnit, read_recordings};
use trajrisk_data::samples::{FrameIndex, SampleBuffers};
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::ttc::TtcParams;
use trajrisk_risk::{Assessment, Lateral, RiskConfig, RiskError, assess};

use crate::config::RunFile;
use crate::pipeline::{SceneOptions, scene_around, scene_vehicle};
use crate::runs::{ModelSource, data_for_model};
use measures::{CvBox, headway, nearest_contact};

/// What a screening does.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenOptions {
    /// Seconds between two screened instants (0: every frame).
    pub every_s: f64,
    /// Horizon of the constant-velocity box search, s.
    pub horizon_s: f64,
    /// Which vehicles a predicted scene holds.
    pub scene: SceneOptions,
    /// Resolution of the box TTC search.
    pub ttc: TtcParams,
}

impl Default for ScreenOptions {
    fn default() -> Self {
        Self {
            every_s: 1.0,
            horizon_s: 5.0,
            scene: SceneOptions::default(),
            ttc: TtcParams::default(),
        }
    }
}

/// Instants predicted in one call of the predictor (their assessments then run in parallel).
const INSTANTS_PER_BATCH: usize = 16;

/// Why the predictive columns of a row are null.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NotAssessed {
    /// Screened without a predictor.
    PredictionOff,
    /// The predictor failed on the instant's batch.
    PredictionFailed,
    /// The ego's local context could not be built.
    NoContext,
    /// The risk engine refused the scene (a value out of range).
    RiskFailed,
}

impl NotAssessed {
    /// The name in the table and the summary.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::PredictionOff => "prediction_off",
            Self::PredictionFailed => "prediction_failed",
            Self::NoContext => "no_context",
            Self::RiskFailed => "risk_failed",
        }
    }
}

/// One vehicle at one screened instant (see [`table::COLUMNS`] for every definition).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScreenRow {
    /// Recording id.
    pub recording: i64,
    /// Vehicle id.
    pub vehicle_id: i64,
    /// The dataset's own frame number.
    pub frame: i64,
    /// Seconds since the recording's first frame.
    pub t_s: f64,
    /// Lane index, 0 = leftmost lane of the carriageway.
    pub lane: i16,
    /// Box centre, road frame, m.
    pub x_m: f64,
    /// Box centre, road frame, m.
    pub y_m: f64,
    /// Velocity along the driving direction, m/s.
    pub vx_mps: f64,
    /// Lateral velocity (left positive), m/s.
    pub vy_mps: f64,
    /// Acceleration along the driving direction, m/s².
    pub ax_mps2: f64,
    /// The same-lane vehicle ahead.
    pub leader_id: Option<i64>,
    /// Bumper-to-bumper gap to the leader, m.
    pub dhw_m: Option<f64>,
    /// `dhw / vx`, s.
    pub thw_s: Option<f64>,
    /// `dhw / closing speed`, s (null when not closing in).
    pub ttc_1d_s: Option<f64>,
    /// `closing² / (2 dhw)`, m/s².
    pub drac_mps2: Option<f64>,
    /// First contact of the constant-velocity boxes with any vehicle, s.
    pub ttc_s: Option<f64>,
    /// The vehicle of that contact.
    pub ttc_other_id: Option<i64>,
    /// Smallest constant-velocity box distance to any vehicle over the horizon, m.
    pub min_distance_m: Option<f64>,
    /// Peak risk of the candidate nearest the recorded behaviour.
    pub risk_max: Option<f64>,
    /// Its probability of contact.
    pub p_contact: Option<f64>,
    /// Lowest peak risk over the candidates.
    pub risk_best: Option<f64>,
    /// The recommended lateral behaviour.
    pub recommended_lateral: Option<Lateral>,
    /// The recommended a_x, m/s².
    pub recommended_accel_mps2: Option<f64>,
    /// Why the predictive columns are null.
    pub not_assessed: Option<NotAssessed>,
}

/// Totals of a screening.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ScreenSummary {
    /// Recordings screened.
    pub recordings: usize,
    /// Screened instants over all recordings.
    pub instants: usize,
    /// Rows (vehicle-instants).
    pub rows: usize,
    /// Rows with a same-lane leader.
    pub with_leader: usize,
    /// Whether a predictor was used.
    pub predicted: bool,
    /// Rows with the predictive columns.
    pub assessed: usize,
    /// Rows without them, by reason.
    pub not_assessed: BTreeMap<NotAssessed, usize>,
    /// Vehicle-instants predicted by the model (the others kept constant velocity).
    pub model_predictions: usize,
}

/// One screened recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScreenedRecording {
    /// Recording id.
    pub recording: i64,
    /// The files it was read from.
    pub files: Vec<PathBuf>,
    /// Its rows: `rows[range]` of the screening.
    pub rows: std::ops::Range<usize>,
}

/// A screening's result: every row, recording after recording, instant after instant, vehicle
/// id ascending within an instant.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Screen {
    /// The rows.
    pub rows: Vec<ScreenRow>,
    /// Per recording.
    pub recordings: Vec<ScreenedRecording>,
    /// Totals.
    pub summary: ScreenSummary,
}

/// Why a screening could not run.
#[derive(Debug, thiserror::Error)]
pub enum ScreenError {
    /// The instants' spacing is not a number of seconds >= 0.
    #[error("every_s must be a number of seconds >= 0 (0: every frame), got {0}")]
    Every(f64),
    /// The box search's horizon is not a positive number of seconds.
    #[error("horizon_s must be a positive number of seconds, got {0}")]
    Horizon(f64),
    /// The risk configuration is out of range.
    #[error(transparent)]
    Risk(#[from] RiskError),
    /// The recordings' protocol cannot be laid out.
    #[error(transparent)]
    Data(#[from] trajrisk_data::DataError),
    /// The model was trained on another time protocol than the recording's.
    #[error("recording {recording}: its samples do not fit the model")]
    Protocol {
        /// Recording id.
        recording: i64,
        /// What differs.
        #[source]
        source: trajrisk_core::ProtocolMismatch,
    },
    /// No vehicle in any recording.
    #[error("nothing to screen: the input holds no vehicle ({recordings} recordings read)")]
    Empty {
        /// Recordings read.
        recordings: usize,
    },
}

/// The screened frames of `rec`: every `every_s` seconds from its first frame (every frame
/// for 0).
pub fn screen_frames(rec: &Recording, every_s: f64) -> Vec<i64> {
    let every = ((every_s * rec.frame_rate_hz).round() as i64).max(1);
    let first = rec.tracks.iter().map(|t| t.first_frame).min();
    let last = rec.tracks.iter().map(|t| t.last_frame()).max();
    match (first, last) {
        (Some(first), Some(last)) => (first..=last).step_by(every as usize).collect(),
        _ => Vec::new(),
    }
}

/// The predictions of one instant: per track index, the prediction in the road frame.
type InstantPredictions = HashMap<usize, Prediction>;

/// Predicts every vehicle with a full history at each of `frames`, in one call; `Err` when the
/// predictor fails on the batch.
fn predict_instants(
    rec: &Recording,
    index: &FrameIndex,
    proto: &FrameProtocol,
    frames: &[i64],
    predictor: &mut Predictor,
) -> Result<Vec<InstantPredictions>, trajrisk_model::error::ModelError> {
    let step_s = proto.step_frames as f64 / rec.frame_rate_hz;
    let mut all = SampleBuffers::new(proto.history_len, proto.future_len);
    let mut targets: Vec<Vec<usize>> = Vec::with_capacity(frames.len());
    for &frame in frames {
        let present: Vec<usize> = (0..rec.carriageways.len().max(1))
            .flat_map(|c| index.at(c, frame).iter().map(|&i| i as usize))
            .collect();
        let (mut buffers, has) = target_samples(rec, index, proto, &present, frame);
        all.append(&mut buffers);
        targets.push(
            present
                .into_iter()
                .zip(has)
                .filter_map(|(k, h)| h.then_some(k))
                .collect(),
        );
    }
    let mut predicted = if all.is_empty() {
        Vec::new()
    } else {
        predictor.predict_buffers(&all, step_s)?
    }
    .into_iter();
    Ok(frames
        .iter()
        .zip(targets)
        .map(|(&frame, ks)| {
            ks.into_iter()
                .filter_map(|k| {
                    let p = predicted.next()?;
                    let s = rec.tracks[k].state_at(frame)?;
                    // Predictions are in the target's frame at t0: shift them to the road frame.
                    Some((k, p.translated(s.x_m, s.y_m)))
                })
                .collect()
        })
        .collect())
}

/// The scene of `ego_id` at `frame`, as [`crate::pipeline::predict_scene`] builds it, with the
/// instant's predictions looked up instead of predicted again.
pub fn scene_from_predictions(
    rec: &Recording,
    index: &FrameIndex,
    proto: &FrameProtocol,
    ego_id: i64,
    frame: i64,
    options: SceneOptions,
    predictions: &HashMap<usize, Prediction>,
) -> Result<Scene, trajrisk_data::context::ContextError> {
    let step_s = proto.step_frames as f64 / rec.frame_rate_hz;
    let mut ctx = local_context(rec, index, ego_id, frame, options.radius_m)?;
    ctx.others.truncate(options.max_others);
    ctx.slots.truncate(options.max_others);
    let mut others = Vec::with_capacity(ctx.others.len());
    for (&k, &slot) in ctx.others.iter().zip(&ctx.slots) {
        let track = &rec.tracks[k];
        let Some(s) = track.state_at(frame) else {
            continue;
        };
        others.push(scene_vehicle(track, s, slot, predictions.get(&k)));
    }
    Ok(scene_around(rec, ctx.ego, frame, proto, step_s, others))
}

/// The predictive columns of an assessment: the keep-lane candidate whose a_x is nearest the
/// ego's current one (`risk_max`, `p_contact`), the lowest peak (`risk_best`), the
/// recommendation.
fn predictive(a: &Assessment, accel_now_mps2: f64) -> (f64, f64, f64, Lateral, f64) {
    let nearest = a
        .candidates
        .iter()
        .filter(|c| c.lateral == Lateral::Keep)
        .min_by(|p, q| {
            (p.accel_mps2 - accel_now_mps2)
                .abs()
                .total_cmp(&(q.accel_mps2 - accel_now_mps2).abs())
        });
    let best = a
        .candidates
        .iter()
        .map(|c| c.max_risk)
        .fold(f64::INFINITY, f64::min);
    let r = a.recommended();
    (
        nearest.map_or(f64::NAN, |c| c.max_risk),
        nearest.map_or(f64::NAN, |c| c.collision_probability),
        best,
        r.lateral,
        r.accel_mps2,
    )
}

/// The surrogate columns of every vehicle present at `frame` (vehicle id ascending), with the
/// track index of each row; the predictive columns null with `PredictionOff`.
fn surrogate_rows(
    rec: &Recording,
    index: &FrameIndex,
    frame: i64,
    first_frame: i64,
    options: &ScreenOptions,
) -> Vec<(usize, ScreenRow)> {
    let mut out = Vec::new();
    for c in 0..rec.carriageways.len().max(1) {
        // The vehicles of the carriageway at the instant: track index, placement, state, box.
        let present: Vec<(usize, Placed, &VehicleState, Option<CvBox>)> = index
            .at(c, frame)
            .iter()
            .filter_map(|&i| {
                let t = &rec.tracks[i as usize];
                let s = t.state_at(frame)?;
                let placed = Placed {
                    key: i,
                    x_m: s.x_m,
                    lane: t.lane_at(frame)?,
                    length_m: t.size.length_m,
                };
                Some((
                    i as usize,
                    placed,
                    s,
                    CvBox::new(s, &t.size, options.horizon_s),
                ))
            })
            .collect();
        let placed: Vec<Placed> = present.iter().map(|v| v.1).collect();
        for (n, (k, p, s, own)) in present.iter().enumerate() {
            let (k, s) = (*k, *s);
            let t = &rec.tracks[k];
            let leader = neighbours::select(p, &placed)[Slot::Ef as usize].map(|i| i as usize);
            let h = leader.and_then(|l| {
                let lt = &rec.tracks[l];
                Some(headway(
                    s,
                    t.size.length_m,
                    lt.state_at(frame)?,
                    lt.size.length_m,
                ))
            });
            let (first, min_distance_m) = match own {
                Some(own) => {
                    let others: Vec<(usize, &CvBox)> = present
                        .iter()
                        .enumerate()
                        .filter(|(m, _)| *m != n)
                        .filter_map(|(_, v)| Some((v.0, v.3.as_ref()?)))
                        .collect();
                    nearest_contact(own, &others, &options.ttc)
                }
                None => (None, None),
            };
            out.push((
                k,
                ScreenRow {
                    recording: rec.recording_id,
                    vehicle_id: t.track_id,
                    frame,
                    t_s: (frame - first_frame) as f64 / rec.frame_rate_hz,
                    lane: p.lane,
                    x_m: s.x_m,
                    y_m: s.y_m,
                    vx_mps: s.vx_mps,
                    vy_mps: s.vy_mps,
                    ax_mps2: s.ax_mps2,
                    leader_id: leader.map(|l| rec.tracks[l].track_id),
                    dhw_m: h.map(|h| h.dhw_m),
                    thw_s: h.and_then(|h| h.thw_s),
                    ttc_1d_s: h.and_then(|h| h.ttc_1d_s),
                    drac_mps2: h.and_then(|h| h.drac_mps2),
                    ttc_s: first.map(|(t, _)| t),
                    ttc_other_id: first.map(|(_, j)| rec.tracks[j].track_id),
                    min_distance_m,
                    risk_max: None,
                    p_contact: None,
                    risk_best: None,
                    recommended_lateral: None,
                    recommended_accel_mps2: None,
                    not_assessed: Some(NotAssessed::PredictionOff),
                },
            ));
        }
    }
    out.sort_by_key(|(_, r)| r.vehicle_id);
    out
}

/// Screens one recording into `out` (rows appended, summary counts added);
/// `progress(done, total)` with the screened instants, before the first and after each batch.
pub fn screen_recording(
    rec: &Recording,
    model: Option<(&FrameProtocol, &mut Predictor)>,
    config: &RiskConfig,
    options: &ScreenOptions,
    out: &mut Screen,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(), ScreenError> {
    let index = FrameIndex::new(rec);
    let frames = screen_frames(rec, options.every_s);
    let first_frame = frames.first().copied().unwrap_or(0);
    let total = frames.len();
    progress(0, total);
    let mut model = model;
    if let Some((proto, predictor)) = model.as_mut() {
        let protocol = TimeProtocol {
            step_s: proto.step_frames as f64 / rec.frame_rate_hz,
            history_len: proto.history_len,
            future_len: proto.future_len,
        };
        predictor
            .config
            .model
            .protocol()
            .check_data(&protocol)
            .map_err(|source| ScreenError::Protocol {
                recording: rec.recording_id,
                source,
            })?;
    }
    let summary = &mut out.summary;
    let start = out.rows.len();
    let mut done = 0;
    for batch in frames.chunks(INSTANTS_PER_BATCH) {
        let mut rows: Vec<(usize, usize, ScreenRow)> = batch
            .par_iter()
            .enumerate()
            .flat_map_iter(|(b, &frame)| {
                surrogate_rows(rec, &index, frame, first_frame, options)
                    .into_iter()
                    .map(move |(k, r)| (b, k, r))
            })
            .collect();
        if let Some((proto, predictor)) = model.as_mut() {
            let proto: &FrameProtocol = proto;
            match predict_instants(rec, &index, proto, batch, predictor) {
                Ok(predicted) => {
                    summary.model_predictions += predicted.iter().map(HashMap::len).sum::<usize>();
                    rows.par_iter_mut().for_each(|(b, _, row)| {
                        let scene = match scene_from_predictions(
                            rec,
                            &index,
                            proto,
                            row.vehicle_id,
                            row.frame,
                            options.scene,
                            &predicted[*b],
                        ) {
                            Ok(s) => s,
                            Err(_) => {
                                row.not_assessed = Some(NotAssessed::NoContext);
                                return;
                            }
                        };
                        match assess(&scene, config) {
                            Ok(a) => {
                                let (risk_max, p, best, lateral, accel) =
                                    predictive(&a, scene.ego.state.ax_mps2);
                                row.risk_max = Some(risk_max);
                                row.p_contact = Some(p);
                                row.risk_best = Some(best);
                                row.recommended_lateral = Some(lateral);
                                row.recommended_accel_mps2 = Some(accel);
                                row.not_assessed = None;
                            }
                            Err(_) => row.not_assessed = Some(NotAssessed::RiskFailed),
                        }
                    });
                }
                Err(_) => {
                    for (_, _, row) in &mut rows {
                        row.not_assessed = Some(NotAssessed::PredictionFailed);
                    }
                }
            }
        }
        out.rows.extend(rows.into_iter().map(|(_, _, r)| r));
        done += batch.len();
        progress(done, total);
    }
    let rows = &out.rows[start..];
    summary.instants += total;
    summary.rows += rows.len();
    summary.with_leader += rows.iter().filter(|r| r.leader_id.is_some()).count();
    for r in rows {
        match r.not_assessed {
            None => summary.assessed += 1,
            Some(why) => *summary.not_assessed.entry(why).or_default() += 1,
        }
    }
    Ok(())
}

/// Screens every recording of `units`; with a predictor, read with `data` (the model's own
/// data configuration), the predictive columns too. Each recording is a stage of `progress`.
/// An error when the input holds no vehicle.
pub fn screen(
    units: &[ReadUnit],
    data: &DataConfig,
    mut predictor: Option<&mut Predictor>,
    config: &RiskConfig,
    options: &ScreenOptions,
    progress: &dyn Progress,
) -> Result<Screen, ScreenError> {
    config.validate().map_err(RiskError::from)?;
    if !(options.every_s.is_finite() && options.every_s >= 0.0) {
        return Err(ScreenError::Every(options.every_s));
    }
    if !(options.horizon_s.is_finite() && options.horizon_s > 0.0) {
        return Err(ScreenError::Horizon(options.horizon_s));
    }
    let mut out = Screen::default();
    out.summary.predicted = predictor.is_some();
    for unit in units {
        let rec = &unit.recording;
        let start = out.rows.len();
        let name = format!("screen {}", rec.recording_id);
        let proto = match predictor {
            Some(_) => Some(unit.protocol(data)?),
            None => None,
        };
        let model = match (&proto, predictor.as_deref_mut()) {
            (Some(p), Some(m)) => Some((p, m)),
            _ => None,
        };
        let mut reported = 0;
        screen_recording(rec, model, config, options, &mut out, &mut |done, total| {
            if done == 0 {
                progress.stage(&name, total as u64);
            } else {
                progress.advance((done - reported) as u64);
            }
            reported = done;
        })?;
        out.recordings.push(ScreenedRecording {
            recording: rec.recording_id,
            files: unit.files.clone(),
            rows: start..out.rows.len(),
        });
    }
    out.summary.recordings = units.len();
    if out.rows.is_empty() {
        return Err(ScreenError::Empty {
            recordings: units.len(),
        });
    }
    Ok(out)
}

/// A screening from input paths to a Parquet file: what `trajrisk screen` and the Python
/// `trajrisk.screen` both run.
#[derive(Debug, Clone)]
pub struct ScreenJob<'a> {
    /// Dataset format of the inputs.
    pub format: Format,
    /// Recording files or directories.
    pub inputs: &'a [PathBuf],
    /// `[data]` and `[risk]` (the defaults without a file).
    pub run_file: &'a RunFile,
    /// The model's run directory (default: the shipped model for the input's kind of traffic).
    pub run: Option<&'a Path>,
    /// Whether to predict and assess (the predictive columns).
    pub predict: bool,
    /// Instants, horizon, scenes.
    pub options: ScreenOptions,
    /// The Parquet file to write.
    pub out: &'a Path,
    /// For NGSIM and CommonRoad, whose files carry no recording id: the id of the first
    /// recording read (default 1, then in input order), so that a caller screening the files
    /// of one input list one by one numbers them as one screening of the whole list would.
    pub first_recording_id: Option<i64>,
}

/// What [`run_job`] did.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// The screening (every row, also written to the file).
    pub screen: Screen,
    /// The model of the predictive columns, if any.
    pub model: Option<String>,
}

/// Reads the inputs, screens them and writes the table atomically (nothing is written when
/// reading or screening fails). Recordings of real traffic (NGSIM, CommonRoad) get the shipped
/// model fine-tuned on real traffic unless a run is given, as in `assess`.
pub fn run_job(job: &ScreenJob<'_>, progress: &dyn Progress) -> anyhow::Result<JobResult> {
    use anyhow::Context as _;
    let real = matches!(job.format, Format::Ngsim | Format::Commonroad);
    let (mut predictor, model, data) = if job.predict {
        let model = ModelSource::for_input(job.run, real);
        let predictor = model.predictor(PREDICT_BATCH)?;
        // The model's inputs are made as its training inputs were.
        let data = data_for_model(job.run_file.data(), &predictor);
        (Some(predictor), Some(model.label()), data)
    } else {
        (None, None, job.run_file.data().clone())
    };
    let (mut units, _) = read_recordings(job.format, job.inputs, &data, progress, false)
        .context("reading the recordings")?;
    if let (Some(first), Format::Ngsim | Format::Commonroad) = (job.first_recording_id, job.format)
    {
        for (k, u) in units.iter_mut().enumerate() {
            u.recording.recording_id = first + k as i64;
        }
    }
    let screened = screen(
        &units,
        &data,
        predictor.as_mut(),
        job.run_file.risk(),
        &job.options,
        progress,
    )
    .context("screening the recordings")?;
    let run = table::RunMetadata {
        version: env!("CARGO_PKG_VERSION"),
        format: job.format.name().to_owned(),
        inputs: units.iter().flat_map(|u| u.files.clone()).collect(),
        every_s: job.options.every_s,
        horizon_s: job.options.horizon_s,
        model: model.clone(),
        summary: screened.summary.clone(),
    };
    table::write_parquet(job.out, &screened.rows, &run)
        .with_context(|| format!("writing {}", job.out.display()))?;
    Ok(JobResult {
        screen: screened,
        model,
    })
}

/// Targets per predictor call (a batch of instants is cut into calls of this size).
const PREDICT_BATCH: usize = 256;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::predict_scene;
    use trajrisk_data::read::NoProgress;

    fn sample() -> (ReadUnit, DataConfig, Predictor) {
        let model = ModelSource::from_arg(None);
        let predictor = model.predictor(PREDICT_BATCH).unwrap();
        let data = data_for_model(&DataConfig::default(), &predictor);
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/highd-sample");
        let (mut units, _) =
            read_recordings(Format::Highd, &[dir], &data, &NoProgress, false).unwrap();
        (units.remove(0), data, predictor)
    }

    /// The screen predicts each vehicle once per instant and builds every ego's scene from
    /// those predictions: it must be the scene `assess` predicts for that ego alone, with each
    /// vehicle on its most probable mode where `assess` gives the modes.
    #[test]
    fn scenes_from_the_instants_predictions_are_the_scenes_assess_predicts() {
        let (unit, data, mut predictor) = sample();
        let rec = &unit.recording;
        let proto = unit.protocol(&data).unwrap();
        let index = FrameIndex::new(rec);
        let frames = [1501, 3001];
        let predicted = predict_instants(rec, &index, &proto, &frames, &mut predictor).unwrap();
        let mut compared = 0;
        for (&frame, preds) in frames.iter().zip(&predicted) {
            for &k in index.at(1, frame).iter().step_by(3) {
                let id = rec.tracks[k as usize].track_id;
                let options = SceneOptions::default();
                let ours =
                    scene_from_predictions(rec, &index, &proto, id, frame, options, preds).unwrap();
                let theirs =
                    predict_scene(rec, &index, &proto, id, frame, &mut predictor, options).unwrap();
                let mut a = ours.clone();
                let mut b = theirs.scene.clone();
                // The batch differs in size, so the network's sums may round differently.
                for (va, vb) in a.others.iter_mut().zip(b.others.iter_mut()) {
                    let best = vb.most_probable_path().map(<[[f64; 2]]>::to_vec);
                    match (&mut va.predicted, &mut best.clone()) {
                        (Some(pa), Some(pb)) => {
                            assert_eq!(pa.len(), pb.len());
                            for (p, q) in pa.iter().zip(pb.iter()) {
                                assert!((p[0] - q[0]).abs() < 1e-4 && (p[1] - q[1]).abs() < 1e-4);
                            }
                            compared += 1;
                        }
                        (None, None) => {}
                        _ => panic!("vehicle {} predicted in one scene only", va.id),
                    }
                    va.predicted = None;
                    vb.predicted = None;
                    vb.modes = None;
                }
                assert_eq!(a, b, "ego {id} at frame {frame}");
            }
        }
        assert!(compared > 20, "{compared} predicted vehicles compared");
    }
}
