//! Assessments and their result types: risk maps over (t, a_x) per lateral behaviour,
//! per-candidate summaries, the relevance filter's verdict, and the decision (admissible
//! candidates, optional behaviours, the recommended candidate). The per-pair arithmetic is in
//! [`crate::kernel`].

use rayon::prelude::*;
use trajrisk_core::scene::{Scene, SceneVehicle};

use crate::RiskError;
use crate::candidate::{EgoCandidate, Lateral, Longitudinal, lateral_targets};
use crate::config::RiskConfig;
use crate::decision::{
    OptionalBehaviour, Recommendation, mark_admissible, optional_behaviours, recommend,
};
use crate::kernel::{
    Context, DrawSink, EgoSlot, PreparedOthers, Scratch, accumulate_draw, candidate_grid,
    ego_envelope, ego_track, min_of, pair_pass_contact, pair_pass_draw, pair_pass_draw_into,
    redo_draw, relevant_vehicles, rescale_pair, temporal_terms,
};
use crate::track::{OtherMotion, TimeGrid, Track};

/// What one candidate risks with one other vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleRisk {
    /// The vehicle's scene id.
    pub id: u64,
    /// TTC of eq. 17, s: the first contact time, or t_f when there is none.
    pub ttc_s: f64,
    /// Whether the boxes touch within `[t0, t0 + t_f]` (a contact at exactly t_f counts).
    pub collides: bool,
    /// Smallest box distance over the time grid, m (0 when they collide).
    pub min_distance_m: f64,
}

/// Summary of one candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateRisk {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Lane centre the candidate ends in, m.
    pub target_y_m: f64,
    /// Longitudinal acceleration a_x, m/s².
    pub accel_mps2: f64,
    /// Longitudinal class of a_x.
    pub longitudinal: Longitudinal,
    /// Maximum of the union risk over the time grid.
    pub max_risk: f64,
    /// max_t Risk(t) - Risk(t0): how far the risk rises above the present one.
    pub risk_rise: f64,
    /// The mean of the union risk over the time grid (the dense-traffic criterion of
    /// [`crate::decision`]).
    pub mean_risk: f64,
    /// Earliest contact with any vehicle, s since t0; `None` when the candidate touches nobody
    /// within the horizon.
    pub first_contact_s: Option<f64>,
    /// The vehicle of that first contact.
    pub first_contact_id: Option<u64>,
    /// Probability that the ego's box touches another vehicle's within the horizon: over the
    /// vehicles' modes (weighted by their probabilities) and, after
    /// [`crate::assess_uncertain`], over the draws within each mode; vehicles independent,
    /// `1 - prod_i (1 - P_i)`. Without modes and draws, 0 or 1 from the prediction.
    pub collision_probability: f64,
    /// The same probability counting only the vehicles ahead of the ego at t0 (centre ahead
    /// of the ego's centre).
    pub collision_probability_ahead: f64,
    /// Whether the decision rule admits it (see [`crate::decision`]).
    pub admissible: bool,
    /// Per vehicle in the union (see [`Assessment::in_union`]), in scene order.
    pub vehicles: Vec<VehicleRisk>,
}

/// Union risk Risk(t) of one lateral behaviour over the (a_x, t) grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RiskMap {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Its lane centre, m.
    pub target_y_m: f64,
    /// Row-major `[accel index][time index]`.
    pub risk: Vec<f64>,
    /// Number of time samples (row length).
    pub n_times: usize,
}

impl RiskMap {
    /// Risk at a_x index `a` and time index `t`.
    pub fn at(&self, a: usize, t: usize) -> f64 {
        self.risk[a * self.n_times + t]
    }

    /// The row of a_x index `a` (Risk over time).
    pub fn row(&self, a: usize) -> &[f64] {
        &self.risk[a * self.n_times..(a + 1) * self.n_times]
    }
}

/// Result of [`assess`].
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// Time grid of the maps, s since t0.
    pub time_s: Vec<f64>,
    /// The a_x grid, m/s².
    pub accel_mps2: Vec<f64>,
    /// One map per lateral behaviour: keep, then left and right where they exist.
    pub maps: Vec<RiskMap>,
    /// All candidates, map by map and a_x ascending within a map.
    pub candidates: Vec<CandidateRisk>,
    /// Index into `candidates` of the recommended behaviour.
    pub recommended: usize,
    /// Whether it is admissible, and why it was chosen.
    pub recommendation: Recommendation,
    /// Per lateral behaviour, the admissible a_x intervals.
    pub optional: Vec<OptionalBehaviour>,
    /// The lowest value of the risk criterion among the candidates the rule lets through before
    /// it (the reference of `admissible_rise`, see [`crate::decision`]); `None` when there is
    /// none.
    pub criterion_reference: Option<f64>,
    /// Scene ids of the vehicles in the union of eq. 21: every vehicle in a slot, and every
    /// other one that some candidate could reach (see [`crate::reach`]).
    pub in_union: Vec<u64>,
    /// Scene ids of the vehicles left out: in no slot, and out of every candidate's reach.
    pub out_of_reach: Vec<u64>,
}

impl Assessment {
    /// The recommended candidate.
    pub fn recommended(&self) -> &CandidateRisk {
        &self.candidates[self.recommended]
    }
}

/// Peak, rise above the first sample and mean of one candidate's row.
pub(crate) fn row_summary(row: &[f64]) -> (f64, f64, f64) {
    // A plain comparison, not f64::max (risks are never NaN): one instruction per sample on
    // the dependency chain instead of three.
    let max_risk = row.iter().fold(0.0, |m, &r| if r > m { r } else { m });
    let risk_rise = max_risk - row.first().copied().unwrap_or(0.0);
    let mean_risk = row.iter().sum::<f64>() / row.len().max(1) as f64;
    (max_risk, risk_rise, mean_risk)
}

/// Max, rise above the first sample, mean and first contact of one candidate's row.
fn summarise(row: &[f64], vehicles: &[VehicleRisk]) -> (f64, f64, f64, Option<f64>, Option<u64>) {
    let (max_risk, risk_rise, mean_risk) = row_summary(row);
    let first = vehicles
        .iter()
        .filter(|v| v.collides)
        .min_by(|a, b| a.ttc_s.total_cmp(&b.ttc_s).then(a.id.cmp(&b.id)));
    let (first_contact_s, first_contact_id) = (first.map(|v| v.ttc_s), first.map(|v| v.id));
    (
        max_risk,
        risk_rise,
        mean_risk,
        first_contact_s,
        first_contact_id,
    )
}

/// Assesses every ego candidate of a scene: risk maps, per-candidate summaries, the optional
/// behaviours and the recommended behaviour (see [`crate::decision`]). Candidates are
/// evaluated in parallel (rayon).
pub fn assess(scene: &Scene, config: &RiskConfig) -> Result<Assessment, RiskError> {
    config.validate()?;
    scene.validate()?;
    let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
    let lanes = scene.lanes_y_m.as_deref().unwrap_or(&config.lanes_y_m);
    let targets = lateral_targets(scene.ego.state.y_m, lanes, config.max_lane_change_m);
    let accels = config.accel_grid_mps2();
    let n_times = grid.len();
    let candidate = |i: usize, row: &[f64], vehicles: Vec<VehicleRisk>, p: (f64, f64)| {
        let target: crate::candidate::LateralTarget = targets[i / accels.len()];
        let accel = accels[i % accels.len()];
        let (max_risk, risk_rise, mean_risk, first_contact_s, first_contact_id) =
            summarise(row, &vehicles);
        CandidateRisk {
            lateral: target.lateral,
            target_y_m: target.target_y_m,
            accel_mps2: accel,
            longitudinal: Longitudinal::classify(accel, config.constant_speed_threshold_mps2),
            max_risk,
            risk_rise,
            mean_risk,
            first_contact_s,
            first_contact_id,
            collision_probability: p.0,
            collision_probability_ahead: p.1,
            admissible: false,
            vehicles,
        }
    };
    let (maps, candidates, in_union, out_of_reach) =
        if scene.others.iter().any(SceneVehicle::is_multimodal) {
            // A vehicle's risk is the probability-weighted risk of its modes, and so is its
            // probability of contact: the modes' paths as weighted draws. What each candidate
            // meets under the most probable paths comes from the same passes.
            let draws = crate::uncertain::mode_draws(scene, &[], 0, 0);
            // Checked above, and the modes' paths are the scene's own.
            debug_assert!(check_draws(scene, &draws, config).is_ok());
            let (e, vehicles) = draws_impl(scene, &draws, config, Outputs::MapsAndVehicles)?;
            let candidates = vehicles
                .into_iter()
                .enumerate()
                .map(|(i, vehicles)| {
                    let (m, a) = (i / accels.len(), i % accels.len());
                    let row = &e.maps[m].risk[a * n_times..(a + 1) * n_times];
                    let p = (e.collision_probability[i], e.collision_probability_ahead[i]);
                    candidate(i, row, vehicles, p)
                })
                .collect();
            (e.maps, candidates, e.in_union, e.out_of_reach)
        } else {
            let others = PreparedOthers::new(scene, config, &grid);
            let ego_size = scene.ego.size_or(config.default_size);
            let (laterals, jobs) = candidate_grid(scene, &targets, &accels, &grid);
            let envelope = ego_envelope(scene, config, &laterals, &grid);
            let (relevant, left_out) = relevant_vehicles(&envelope, &[&others], &grid, config);
            let in_union = relevant.iter().map(|&i| scene.others[i].id).collect();
            let out_of_reach = left_out.iter().map(|&i| scene.others[i].id).collect();
            let ctx = Context::new(grid, config, &others, relevant);
            let ego = &scene.ego;
            let ahead_ids: Vec<u64> = scene
                .others
                .iter()
                .filter(|v| v.state.x_m > ego.state.x_m)
                .map(|v| v.id)
                .collect();
            let evaluate =
                |(slot, buffers): &mut (EgoSlot, Scratch),
                 (i, (&(m, accel), row)): (usize, (&(usize, f64), &mut [f64]))| {
                    let track = ego_track(slot, ego, accel, &laterals[m], ego_size, &grid, config);
                    let vehicles = ctx.evaluate(track, buffers, row);
                    // Under the mean prediction a contact is certain or excluded.
                    let contact = |ahead_only: bool| {
                        let touches = vehicles
                            .iter()
                            .any(|v| v.collides && (!ahead_only || ahead_ids.contains(&v.id)));
                        if touches { 1.0 } else { 0.0 }
                    };
                    let p = (contact(false), contact(true));
                    candidate(i, row, vehicles, p)
                };
            let init = || (EgoSlot::default(), Scratch::default());
            // Every candidate's row goes straight into one buffer: the maps' rows, map by map
            // (the jobs' order).
            let mut rows = vec![0.0f64; jobs.len() * n_times];
            // With one thread the candidates run on the calling thread: handing them to the
            // pool's only worker and waiting for it costs two thread wake-ups and nothing runs
            // alongside.
            let candidates: Vec<CandidateRisk> = if rayon::current_num_threads() <= 1 {
                let mut state = init();
                jobs.iter()
                    .zip(rows.chunks_exact_mut(n_times))
                    .enumerate()
                    .map(|job| evaluate(&mut state, job))
                    .collect()
            } else {
                jobs.par_iter()
                    .zip(rows.par_chunks_exact_mut(n_times))
                    .enumerate()
                    .with_min_len(8)
                    .map_init(init, evaluate)
                    .collect()
            };
            let per_map = accels.len() * n_times;
            let maps: Vec<RiskMap> = targets
                .iter()
                .zip(rows.chunks(per_map))
                .map(|(t, risk)| RiskMap {
                    lateral: t.lateral,
                    target_y_m: t.target_y_m,
                    risk: risk.to_vec(),
                    n_times,
                })
                .collect();
            (maps, candidates, in_union, out_of_reach)
        };
    let mut assessment = Assessment {
        time_s: grid.times_s(),
        accel_mps2: accels,
        maps,
        candidates,
        recommended: 0,
        recommendation: Recommendation {
            index: 0,
            admissible: false,
            reason: String::new(),
        },
        optional: Vec::new(),
        criterion_reference: None,
        in_union,
        out_of_reach,
    };
    assessment.decide(scene.ego.state.ax_mps2, config);
    Ok(assessment)
}

impl Assessment {
    /// Marks the admissible candidates, the optional behaviours and the recommended candidate
    /// from the candidates' contacts, collision probabilities and risks (see
    /// [`crate::decision`]); `accel_now_mps2` is the ego's current a_x.
    pub fn decide(&mut self, accel_now_mps2: f64, config: &RiskConfig) {
        self.criterion_reference = mark_admissible(&mut self.candidates, config);
        self.recommendation = recommend(&self.candidates, accel_now_mps2, config);
        self.recommended = self.recommendation.index;
        self.optional = optional_behaviours(&self.maps, &self.candidates);
    }
}

/// The uncertainty-aware assessment (beyond the paper): the risk of every candidate over
/// sampled predictions of the other vehicles.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedAssessment {
    /// Number of sampled predictions per vehicle.
    pub samples: usize,
    /// E[Risk(t)] per lateral behaviour, in the layout of [`Assessment::maps`].
    pub maps: Vec<RiskMap>,
    /// Per candidate, in the order of [`Assessment::candidates`]: max over t of E[Risk(t)]
    /// (the peak of the expected risk; not an expected maximum).
    pub max_expected_risk: Vec<f64>,
    /// Per candidate: E[max_t Risk(t)], the mean over the sampled scenes (draw k of every
    /// vehicle together) of each scene's maximum risk. Its expectation is at least that of
    /// `max_expected_risk`, but the two are estimated differently (the product form uses
    /// every combination of draws, this one the K paired scenes), so a single estimate can
    /// fall slightly below.
    pub expected_max_risk: Vec<f64>,
    /// Per candidate: the probability that the ego's box touches another vehicle's within the
    /// horizon, under the sampling model of the draws (see ARCHITECTURE.md: with one draw per
    /// trajectory it is near the lower end of what the per-step marginals allow).
    pub collision_probability: Vec<f64>,
    /// Per candidate: the same probability counting only the vehicles ahead of the ego at t0
    /// (centre ahead of the ego's centre): the contacts the ego would be answerable for.
    pub collision_probability_ahead: Vec<f64>,
    /// Scene ids of the vehicles in the union (in a slot, or reachable in the scene or in
    /// any draw).
    pub in_union: Vec<u64>,
    /// Scene ids of the vehicles out of every candidate's reach in the scene and every draw.
    pub out_of_reach: Vec<u64>,
}

/// Assesses every candidate of `scene` against `samples`: scenes identical to `scene` except for
/// the other vehicles' `predicted` positions, each a draw of every vehicle's trajectory (a
/// vehicle without a prediction in `scene` keeps its constant velocity and is evaluated once).
///
/// The vehicles' draws are taken as independent, so the union of eq. 21 averages vehicle by
/// vehicle: E[Risk(t)] = 1 - Π_i E[1 - risk_i(t)], and the collision probability is
/// 1 - Π_i (1 - P_i) with P_i the fraction of draws of vehicle i that touch the ego. This uses
/// every draw of every vehicle against every draw of the others (K^N combinations for the cost
/// of K N pair evaluations), and each candidate's track is built once for all draws.
/// E[max_t Risk(t)] has no such product form; it is the mean over the K sampled scenes.
pub fn assess_expected(
    scene: &Scene,
    samples: &[Scene],
    config: &RiskConfig,
) -> Result<ExpectedAssessment, RiskError> {
    let k = samples.len();
    let draws = Draws {
        offsets: Vec::new(),
        scenes: samples.to_vec(),
        groups: scene
            .others
            .iter()
            .map(|v| {
                if v.predicted.is_some() && k > 0 {
                    vec![(k, 1.0)]
                } else {
                    Vec::new()
                }
            })
            .collect(),
    };
    assess_draws(scene, &draws, config)
}

/// Weighted draws of the other vehicles' trajectories: scene `s` of `scenes` holds draw `s` of
/// every vehicle that has one, `groups[i]` lists vehicle i's draws in order as runs of
/// equally weighted draws, `(count, weight of the whole run)` (e.g. one run per manoeuvre mode,
/// weighing its probability; a vehicle's runs weigh 1 together); a vehicle with no run keeps the
/// scene's own motion, evaluated once.
#[derive(Debug, Clone, PartialEq)]
pub struct Draws {
    /// The sampled scenes, identical to the scene but for the others' `predicted` paths.
    pub scenes: Vec<Scene>,
    /// Per vehicle of the scene, its runs of equally weighted draws: (count, the run's weight).
    pub groups: Vec<Vec<(usize, f64)>>,
    /// Per vehicle, the scene its draw 0 is in (draw `d` in scene `(d + offset) % scenes`):
    /// a random rotation keeps the runs of one vehicle's modes from always meeting the same
    /// runs of another's in the paired scenes of `E[max_t Risk(t)]`. Empty: all 0.
    pub offsets: Vec<usize>,
}

/// [`assess_expected`] over weighted draws (see [`Draws`]): `E[1 - risk_i(t)]` and `P_i` are
/// the weighted means over vehicle i's draws; `E[max_t Risk(t)]` the mean over the scenes.
pub fn assess_draws(
    scene: &Scene,
    draws: &Draws,
    config: &RiskConfig,
) -> Result<ExpectedAssessment, RiskError> {
    check_draws(scene, draws, config)?;
    Ok(draws_impl(scene, draws, config, Outputs::Maps)?.0)
}

/// The collision probabilities of [`assess_draws`] alone (per candidate: P(contact),
/// P(contact ahead)), the same counts: per pair only the certificate and, where it does not
/// prove the boxes apart, the TTC search, with none of the risk terms of the expected maps.
pub(crate) fn draw_probabilities(
    scene: &Scene,
    draws: &Draws,
    config: &RiskConfig,
) -> Result<(Vec<f64>, Vec<f64>), RiskError> {
    check_draws(scene, draws, config)?;
    let (e, _) = draws_impl(scene, draws, config, Outputs::Probabilities)?;
    Ok((e.collision_probability, e.collision_probability_ahead))
}

/// What [`draws_impl`] computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outputs {
    /// The collision probabilities alone (the maps and risk peaks it returns are then not
    /// computed).
    Probabilities,
    /// Everything of [`assess_draws`].
    Maps,
    /// [`Self::Maps`] and, per candidate, what [`Context::evaluate`] says of each vehicle in
    /// the union of the scene's own motion (its most probable paths): from the draw whose
    /// path is that vehicle's most probable one (the draws must hold it, as the modes' own
    /// paths do; else [`RiskError::Samples`]), or the scene's own motion evaluated once.
    MapsAndVehicles,
}

/// Checks the configuration, the scene and its draws: every scene valid, the draws' scenes
/// the scene's vehicles and ego, their runs within the draws with finite weights.
fn check_draws(scene: &Scene, draws: &Draws, config: &RiskConfig) -> Result<(), RiskError> {
    let samples = draws.scenes.as_slice();
    config.validate()?;
    scene.validate()?;
    if draws.groups.len() != scene.others.len()
        || draws.groups.iter().any(|g| {
            let n: usize = g.iter().map(|&(n, _)| n).sum();
            n > samples.len() || g.iter().any(|&(_, w)| !(w.is_finite() && w >= 0.0))
        })
    {
        return Err(RiskError::Samples);
    }
    for s in samples {
        s.validate()?;
        let same = s.others.len() == scene.others.len()
            && s.others
                .iter()
                .zip(&scene.others)
                .all(|(a, b)| a.id == b.id);
        if !same || s.ego != scene.ego {
            return Err(RiskError::Samples);
        }
    }
    Ok(())
}

/// [`assess_draws`] with the outputs `outputs`; the per-candidate vehicles are empty unless
/// [`Outputs::MapsAndVehicles`]. The inputs must pass [`check_draws`]: the callers check
/// them (`assess` built its draws from a scene it checked).
fn draws_impl(
    scene: &Scene,
    draws: &Draws,
    config: &RiskConfig,
    outputs: Outputs,
) -> Result<(ExpectedAssessment, Vec<Vec<VehicleRisk>>), RiskError> {
    let maps_wanted = outputs != Outputs::Probabilities;
    let vehicles_wanted = outputs == Outputs::MapsAndVehicles;
    let samples = draws.scenes.as_slice();
    let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
    let base = PreparedOthers::new(scene, config, &grid);
    // The draws' splines and tracks (a tenth of the work at K = 100) on every thread too, one
    // scene a job (a scene of modes has only a few).
    let prepare = |s: &Scene| PreparedOthers::new(s, config, &grid);
    let drawn: Vec<PreparedOthers> = if rayon::current_num_threads() <= 1 {
        samples.iter().map(prepare).collect()
    } else {
        samples.par_iter().map(prepare).collect()
    };
    let lanes = scene.lanes_y_m.as_deref().unwrap_or(&config.lanes_y_m);
    let targets = lateral_targets(scene.ego.state.y_m, lanes, config.max_lane_change_m);
    let accels = config.accel_grid_mps2();
    let ego_size = scene.ego.size_or(config.default_size);
    let (laterals, jobs) = candidate_grid(scene, &targets, &accels, &grid);
    let envelope = ego_envelope(scene, config, &laterals, &grid);
    let mut motions: Vec<&PreparedOthers> = vec![&base];
    motions.extend(drawn.iter());
    let (relevant, left_out) = relevant_vehicles(&envelope, &motions, &grid, config);
    let in_union = relevant.iter().map(|&i| scene.others[i].id).collect();
    let out_of_reach = left_out.iter().map(|&i| scene.others[i].id).collect();
    // The vehicles reported per candidate: those in the union of the scene's own motion.
    let reported = if vehicles_wanted {
        relevant_vehicles(&envelope, &[&base], &grid, config).0
    } else {
        Vec::new()
    };
    // Per vehicle in the union: its draws with their runs of weights, or the scene's own
    // motion once.
    let once = [(1usize, 1.0f64)];
    let n_scenes = samples.len().max(1);
    let per_vehicle = relevant
        .iter()
        .map(|&i| {
            let groups = draws.groups[i].as_slice();
            let n: usize = groups.iter().map(|&(n, _)| n).sum();
            let offset = draws.offsets.get(i).copied().unwrap_or(0) % n_scenes;
            let ahead = scene.others[i].state.x_m > scene.ego.state.x_m;
            let (id, report) = (scene.others[i].id, reported.contains(&i));
            if n > 0 {
                let tracks = (0..n)
                    .map(|d| &drawn[(d + offset) % n_scenes].tracks[i])
                    .collect();
                // The draw on the most probable path, whose pass tells what the scene's own
                // motion does (the same path makes the same track).
                let report = if report {
                    let path = scene.others[i].most_probable_path();
                    let own = (0..n).find(|&d| {
                        samples[(d + offset) % n_scenes].others[i]
                            .predicted
                            .as_deref()
                            == path
                    });
                    Some(own.ok_or(RiskError::Samples)?)
                } else {
                    None
                };
                Ok(VehicleDraws {
                    tracks,
                    runs: groups,
                    offset,
                    ahead,
                    id,
                    report,
                })
            } else {
                Ok(VehicleDraws {
                    tracks: vec![&base.tracks[i]],
                    runs: &once[..],
                    offset: 0,
                    ahead,
                    id,
                    report: report.then_some(0),
                })
            }
        })
        .collect::<Result<Vec<VehicleDraws>, RiskError>>()?;
    let ctx = Context::new(grid, config, &base, relevant);
    let ego = &scene.ego;
    let n = grid.len();
    let len = ctx.padded_len;
    let ones = vec![1f32; len];
    // Candidates go in blocks that meet every draw together: a draw's track is read once per
    // block instead of once per candidate (the draws of all vehicles do not fit in the
    // cache). Each candidate's arithmetic is unchanged: vehicle by vehicle, draw by draw.
    const BLOCK: usize = 8;
    let init = || {
        (
            Vec::<EgoSlot>::new(),
            [
                vec![0f32; len],
                vec![0f32; len],
                vec![0f32; len],
                vec![0f32; len],
            ],
            vec![0f32; len],
            Vec::new(),
            Vec::new(),
        )
    };
    type BlockState = (Vec<EgoSlot>, [Vec<f32>; 4], Vec<f32>, Vec<f32>, Vec<usize>);
    let run_block = |(
        slots,
        [keep_one, sum_before, scene_before, lb_sq],
        spatial,
        temporal,
        near,
    ): &mut BlockState,
                     block: &[(usize, f64)]| {
        let nb = block.len();
        slots.resize_with(nb.max(slots.len()), EgoSlot::default);
        let tracks: Vec<&Track<EgoCandidate>> = slots
            .iter_mut()
            .zip(block)
            .map(|(slot, &(m, accel))| {
                ego_track(slot, ego, accel, &laterals[m], ego_size, &grid, config)
            })
            .collect();
        let rows = if maps_wanted { nb } else { 0 };
        let mut keep_all = vec![1.0f64; rows * n];
        let mut no_collision = vec![1.0f64; nb];
        let mut no_collision_ahead = vec![1.0f64; nb];
        // Per candidate and scene, and per candidate for the sum over a vehicle's
        // draws: rows of the padded length, so that the accumulation runs whole
        // chunks of eight (the lanes past the last sample are never read).
        let mut scene_keep = vec![1f32; rows * len * n_scenes];
        let mut mean_keep = vec![0f32; rows * len];
        let mut vehicle_keep = vec![0f64; rows * n];
        let mut hits = vec![0usize; nb];
        let mut vehicle_hits = vec![0f64; nb];
        // Per candidate: whether every draw of the vehicle touched it so far, and whether
        // the vehicle is left out (below).
        let mut every_draw_hit = vec![true; nb];
        let mut settled = vec![false; nb];
        let mut vehicles: Vec<Vec<VehicleRisk>> = vec![Vec::new(); nb];
        let terms = (
            ctx.step_s.as_slice(),
            ctx.ttc.contact_tolerance_m as f32,
            ctx.temporal_no_contact.as_slice(),
        );
        for v in &per_vehicle {
            let (draws, groups, offset, ahead) = (&v.tracks, v.runs, v.offset, &v.ahead);
            vehicle_keep.iter_mut().for_each(|v| *v = 0.0);
            vehicle_hits.iter_mut().for_each(|h| *h = 0.0);
            every_draw_hit.iter_mut().for_each(|h| *h = true);
            // For the probabilities alone, a candidate whose P(contact) and P(contact
            // ahead) this vehicle can no longer change is left out: both already 1 (a
            // vehicle ahead touched it in every draw), or P already 1 and the vehicle not
            // ahead. Its factor would multiply an exact 0.
            for b in 0..nb {
                settled[b] = !maps_wanted
                    && (no_collision_ahead[b] == 0.0 || (!*ahead && no_collision[b] == 0.0));
            }
            // One run of equally weighted draws at a time: the kernel sums its factors,
            // the run's weight scales the sum.
            let mut first = 0;
            for &(count, weight) in groups.iter() {
                hits.iter_mut().for_each(|h| *h = 0);
                mean_keep.iter_mut().for_each(|v| *v = 0.0);
                for (k, other) in draws.iter().enumerate().skip(first).take(count) {
                    for (b, track) in tracks.iter().enumerate() {
                        if settled[b] {
                            continue;
                        }
                        let pairs = (&ctx.weights, *track, *other);
                        let report = v.report == Some(k);
                        let lb = report.then_some(lb_sq.as_mut_slice());
                        let (hit, pass) = if !maps_wanted {
                            let pass = pair_pass_contact(pairs.0, pairs.1, pairs.2, terms);
                            (ctx.first_contact(track, other, pass), pass)
                        } else if draws.len() == 1 {
                            // Drawn once: its factors 1 - risk_i(t) go into every scene.
                            let pass = pair_pass_draw(
                                pairs.0, pairs.1, pairs.2, terms, keep_one, spatial, lb,
                            );
                            let hit = ctx.first_contact(track, other, pass);
                            if let Some(t) = hit {
                                temporal_terms(&ctx.weights, t, &ctx.times_s, len, temporal);
                                rescale_pair(temporal, spatial, &ones, keep_one);
                            }
                            let mean = &mut mean_keep[b * len..(b + 1) * len];
                            let scenes =
                                &mut scene_keep[b * len * n_scenes..(b + 1) * len * n_scenes];
                            accumulate_draw(keep_one, mean, scenes);
                            (hit, pass)
                        } else {
                            // Scene k holds draw k of every vehicle.
                            let row = (b * n_scenes + (k + offset) % n_scenes) * len;
                            let mut sink = DrawSink {
                                sum: &mut mean_keep[b * len..(b + 1) * len],
                                scene: &mut scene_keep[row..row + len],
                                sum_before,
                                scene_before,
                            };
                            let pass = pair_pass_draw_into(
                                pairs.0,
                                pairs.1,
                                pairs.2,
                                terms,
                                spatial,
                                sink.reborrow(),
                                lb,
                            );
                            let hit = ctx.first_contact(track, other, pass);
                            if let Some(t) = hit {
                                temporal_terms(&ctx.weights, t, &ctx.times_s, len, temporal);
                                redo_draw(temporal, spatial, sink);
                            }
                            (hit, pass)
                        };
                        hits[b] += usize::from(hit.is_some());
                        if report {
                            vehicles[b].push(ctx.vehicle_risk(
                                track,
                                (other, v.id),
                                hit,
                                pass,
                                lb_sq,
                                near,
                            ));
                        }
                    }
                }
                for b in 0..nb {
                    every_draw_hit[b] &= hits[b] == count;
                    vehicle_hits[b] += weight * (hits[b] as f64 / count as f64);
                    if !maps_wanted {
                        continue;
                    }
                    let (keep, mean) = (
                        &mut vehicle_keep[b * n..(b + 1) * n],
                        &mean_keep[b * len..b * len + n],
                    );
                    // One weight per draw: a product per sample instead of a division.
                    let per_draw = weight / count as f64;
                    for (a, &s) in keep.iter_mut().zip(mean) {
                        *a += per_draw * f64::from(s);
                    }
                }
                first += count;
            }
            for b in 0..nb {
                if maps_wanted {
                    let (keep, vehicle) = (
                        &mut keep_all[b * n..(b + 1) * n],
                        &vehicle_keep[b * n..(b + 1) * n],
                    );
                    for (a, &s) in keep.iter_mut().zip(vehicle) {
                        *a *= s;
                    }
                }
                if settled[b] {
                    continue;
                }
                // Every draw of every run touched: P_i is 1 exactly, whatever the rounding
                // of the runs' weights.
                let miss = if every_draw_hit[b] {
                    0.0
                } else {
                    (1.0 - vehicle_hits[b]).max(0.0)
                };
                no_collision[b] *= miss;
                if *ahead {
                    no_collision_ahead[b] *= miss;
                }
            }
        }
        vehicles
            .into_iter()
            .enumerate()
            .map(|(b, vehicles)| {
                let (p, p_ahead) = (1.0 - no_collision[b], 1.0 - no_collision_ahead[b]);
                if !maps_wanted {
                    return (vec![0.0; n], 0.0, p, p_ahead, vehicles);
                }
                let row: Vec<f64> = keep_all[b * n..(b + 1) * n]
                    .iter()
                    .map(|&k| (1.0 - k).clamp(0.0, 1.0))
                    .collect();
                // max_t (1 - keep) is 1 - min_t keep (both monotone, so the same
                // value as clamping every sample).
                let expected_max = scene_keep[b * len * n_scenes..(b + 1) * len * n_scenes]
                    .chunks_exact(len)
                    .map(|keep| (1.0 - f64::from(min_of(&keep[..n]))).clamp(0.0, 1.0))
                    .sum::<f64>()
                    / n_scenes as f64;
                (row, expected_max, p, p_ahead, vehicles)
            })
            .collect()
    };
    // With one thread the blocks run on the calling thread (see `assess`).
    // Per candidate: E[Risk(t)] row, E[max_t Risk(t)], P(contact), P(contact ahead), the
    // reported vehicles.
    type CandidateResult = (Vec<f64>, f64, f64, f64, Vec<VehicleRisk>);
    let blocks: Vec<Vec<CandidateResult>> = if rayon::current_num_threads() <= 1 {
        let mut state = init();
        jobs.chunks(BLOCK)
            .map(|block| run_block(&mut state, block))
            .collect()
    } else {
        jobs.par_chunks(BLOCK).map_init(init, run_block).collect()
    };
    let results = blocks.into_iter().flatten();
    let mut maps: Vec<RiskMap> = targets
        .iter()
        .map(|t| RiskMap {
            lateral: t.lateral,
            target_y_m: t.target_y_m,
            risk: Vec::with_capacity(accels.len() * n),
            n_times: n,
        })
        .collect();
    let mut max_expected_risk = Vec::with_capacity(jobs.len());
    let mut expected_max_risk = Vec::with_capacity(jobs.len());
    let mut collision_probability = Vec::with_capacity(jobs.len());
    let mut collision_probability_ahead = Vec::with_capacity(jobs.len());
    let mut vehicles = Vec::with_capacity(if vehicles_wanted { jobs.len() } else { 0 });
    for ((m, _), (row, expected_max, p, p_ahead, v)) in jobs.iter().zip(results) {
        collision_probability_ahead.push(p_ahead);
        max_expected_risk.push(row.iter().fold(0.0, |m, &r| if r > m { r } else { m }));
        expected_max_risk.push(expected_max);
        maps[*m].risk.extend_from_slice(&row);
        collision_probability.push(p);
        if vehicles_wanted {
            vehicles.push(v);
        }
    }
    let e = ExpectedAssessment {
        samples: samples.len(),
        maps,
        max_expected_risk,
        expected_max_risk,
        collision_probability,
        collision_probability_ahead,
        in_union,
        out_of_reach,
    };
    Ok((e, vehicles))
}

/// One vehicle of [`draws_impl`]'s union.
struct VehicleDraws<'d> {
    /// Its draws' tracks, in order (the scene's own motion once for a vehicle not drawn).
    tracks: Vec<&'d Track<OtherMotion>>,
    /// Its runs of equally weighted draws, `(count, weight)`.
    runs: &'d [(usize, f64)],
    /// The scene its draw 0 is in (see [`Draws::offsets`]).
    offset: usize,
    /// Whether it is ahead of the ego at t0.
    ahead: bool,
    /// Its scene id.
    id: u64,
    /// With the reported vehicles: the draw on its most probable path.
    report: Option<usize>,
}
