//! Risk maps over (t, a_x) per lateral behaviour, per-candidate summaries and the
//! recommended behaviour.

use rayon::prelude::*;
use trajrisk_core::scene::Scene;

use crate::RiskError;
use crate::candidate::{EgoCandidate, Lateral, Longitudinal, Quintic, lateral_targets};
use crate::config::RiskConfig;
use crate::obb::{distance_disjoint_obb_obb, margins_obb_obb};
use crate::risk::{RiskWeights, exp_neg, exp_neg_f32};
use crate::spline::CubicSpline2;
use crate::track::{OtherMotion, TimeGrid, Track};
use crate::ttc::{TtcParams, time_to_collision};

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
    /// Per other vehicle, in scene order.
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
}

impl Assessment {
    /// The recommended candidate.
    pub fn recommended(&self) -> &CandidateRisk {
        &self.candidates[self.recommended]
    }
}

/// The other vehicles of a scene, prepared once and shared by every candidate.
#[derive(Debug, Clone)]
pub struct PreparedOthers {
    ids: Vec<u64>,
    tracks: Vec<Track<OtherMotion>>,
}

impl PreparedOthers {
    /// Splines (or constant velocity) through every vehicle's predictions, sampled on `grid`.
    pub fn new(scene: &Scene, config: &RiskConfig, grid: &TimeGrid) -> Self {
        let mut ids = Vec::with_capacity(scene.others.len());
        let mut tracks = Vec::with_capacity(scene.others.len());
        for other in &scene.others {
            let p0 = [other.x_m, other.y_m];
            let v0 = [other.vx_mps, other.vy_mps];
            let spline = other.predicted.as_ref().and_then(|pts| {
                let mut knots = Vec::with_capacity(pts.len() + 1);
                knots.push(p0);
                knots.extend_from_slice(pts);
                CubicSpline2::new(scene.dt_s, &knots, v0)
            });
            let motion = match spline {
                Some(s) => OtherMotion::Spline(s),
                None => OtherMotion::ConstantVelocity {
                    position_m: p0,
                    velocity_mps: v0,
                },
            };
            let size = other.size_or(config.default_size);
            ids.push(other.id);
            tracks.push(Track::new(
                motion,
                size.length_m,
                size.width_m,
                grid,
                config.heading_hold_speed_mps,
            ));
        }
        Self { ids, tracks }
    }
}

/// Assesses every ego candidate of a scene: risk maps, per-candidate summaries and the
/// recommended behaviour. Candidates are evaluated in parallel (rayon).
///
/// Recommendation: the lowest maximum risk; candidates within `tie_tolerance` of it are tied
/// and broken towards keeping the lane (keep, then left, then right), then towards keeping
/// speed (smallest |a_x|), then towards braking (negative a_x).
pub fn assess(scene: &Scene, config: &RiskConfig) -> Result<Assessment, RiskError> {
    config.validate()?;
    scene.validate()?;
    let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
    let others = PreparedOthers::new(scene, config, &grid);
    let lanes = scene.lanes_y_m.as_deref().unwrap_or(&config.lanes_y_m);
    let targets = lateral_targets(scene.ego.y_m, lanes, config.max_lane_change_m);
    let accels = config.accel_grid_mps2();
    let ego_size = scene.ego.size_or(config.default_size);
    let ctx = Context::new(grid, config, &others);
    let (laterals, jobs) = candidate_grid(scene, &targets, &accels, &grid);
    let ego = &scene.ego;
    let results: Vec<(Vec<f64>, CandidateRisk)> = jobs
        .par_iter()
        .with_min_len(8)
        .map_init(
            || (None::<Track<EgoCandidate>>, Scratch::default()),
            |(scratch, buffers), &(m, accel)| {
                let target = targets[m];
                let track = ego_track(scratch, ego, accel, &laterals[m], ego_size, &grid, config);
                let (row, vehicles) = ctx.evaluate(track, buffers);
                let max_risk = row.iter().copied().fold(0.0, f64::max);
                let candidate = CandidateRisk {
                    lateral: target.lateral,
                    target_y_m: target.target_y_m,
                    accel_mps2: accel,
                    longitudinal: Longitudinal::classify(
                        accel,
                        config.constant_speed_threshold_mps2,
                    ),
                    max_risk,
                    vehicles,
                };
                (row, candidate)
            },
        )
        .collect();

    let n_times = grid.len();
    let mut maps: Vec<RiskMap> = targets
        .iter()
        .map(|t| RiskMap {
            lateral: t.lateral,
            target_y_m: t.target_y_m,
            risk: Vec::with_capacity(accels.len() * n_times),
            n_times,
        })
        .collect();
    let mut candidates = Vec::with_capacity(results.len());
    for ((m, _), (row, candidate)) in jobs.iter().zip(results) {
        maps[*m].risk.extend_from_slice(&row);
        candidates.push(candidate);
    }
    let recommended = recommend(&candidates, config.tie_tolerance);
    Ok(Assessment {
        time_s: grid.times_s(),
        accel_mps2: accels,
        maps,
        candidates,
        recommended,
    })
}

/// The lateral profiles (shared by every a_x, so sampled once per target) and the candidate
/// list `(target index, a_x)`, map by map and a_x ascending.
fn candidate_grid(
    scene: &Scene,
    targets: &[crate::candidate::LateralTarget],
    accels: &[f64],
    grid: &TimeGrid,
) -> (Vec<LateralTable>, Vec<(usize, f64)>) {
    let ego = &scene.ego;
    let laterals = targets
        .iter()
        .map(|t| {
            let q = Quintic::new(
                ego.y_m,
                ego.vy_mps,
                ego.ay_mps2,
                t.target_y_m,
                scene.horizon_s,
            );
            LateralTable::new(q, grid)
        })
        .collect();
    let jobs = (0..targets.len())
        .flat_map(|m| accels.iter().map(move |&a| (m, a)))
        .collect();
    (laterals, jobs)
}

/// The ego candidate with acceleration `accel` and lateral profile `table`, sampled on the grid
/// into the reusable `slot`.
fn ego_track<'t>(
    slot: &'t mut Option<Track<EgoCandidate>>,
    ego: &trajrisk_core::scene::SceneEgo,
    accel: f64,
    table: &LateralTable,
    ego_size: trajrisk_core::VehicleSize,
    grid: &TimeGrid,
    config: &RiskConfig,
) -> &'t Track<EgoCandidate> {
    let motion = EgoCandidate::new(ego.x_m, ego.vx_mps, accel, table.quintic);
    let track = match slot {
        Some(track) => track,
        None => slot.insert(Track::new(
            motion,
            ego_size.length_m,
            ego_size.width_m,
            grid,
            config.heading_hold_speed_mps,
        )),
    };
    track.reset_with(motion, grid, |j, t| {
        let (x, vx) = motion.longitudinal(t);
        let ax = if t >= motion.stop_s { 0.0 } else { accel.abs() };
        (
            [x, table.y_m[j]],
            [vx, table.vy_mps[j]],
            [ax, table.accel_bound_mps2[j]],
        )
    });
    track
}

/// The uncertainty-aware assessment (beyond the paper): the risk of every candidate averaged
/// over sampled predictions of the other vehicles.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedAssessment {
    /// Number of sampled predictions per vehicle.
    pub samples: usize,
    /// E[Risk(t)] per lateral behaviour, in the layout of [`Assessment::maps`].
    pub maps: Vec<RiskMap>,
    /// Per candidate, in the order of [`Assessment::candidates`]: max over t of E[Risk(t)].
    pub expected_max_risk: Vec<f64>,
    /// Per candidate: the probability that the ego's box touches another vehicle's within the
    /// horizon.
    pub collision_probability: Vec<f64>,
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
pub fn assess_expected(
    scene: &Scene,
    samples: &[Scene],
    config: &RiskConfig,
) -> Result<ExpectedAssessment, RiskError> {
    config.validate()?;
    scene.validate()?;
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
    let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
    let base = PreparedOthers::new(scene, config, &grid);
    let drawn: Vec<PreparedOthers> = samples
        .iter()
        .map(|s| PreparedOthers::new(s, config, &grid))
        .collect();
    // Per vehicle: its draws, or the scene's own motion once.
    let per_vehicle: Vec<Vec<&Track<OtherMotion>>> = (0..scene.others.len())
        .map(|i| {
            if scene.others[i].predicted.is_some() && !drawn.is_empty() {
                drawn.iter().map(|d| &d.tracks[i]).collect()
            } else {
                vec![&base.tracks[i]]
            }
        })
        .collect();
    let lanes = scene.lanes_y_m.as_deref().unwrap_or(&config.lanes_y_m);
    let targets = lateral_targets(scene.ego.y_m, lanes, config.max_lane_change_m);
    let accels = config.accel_grid_mps2();
    let ego_size = scene.ego.size_or(config.default_size);
    let ctx = Context::new(grid, config, &base);
    let (laterals, jobs) = candidate_grid(scene, &targets, &accels, &grid);
    let ego = &scene.ego;
    let n = grid.len();
    let results: Vec<(Vec<f64>, f64)> = jobs
        .par_iter()
        .map_init(
            || {
                (
                    None::<Track<EgoCandidate>>,
                    vec![0f32; n],
                    vec![0f32; n],
                    vec![0f32; n],
                    Vec::new(),
                )
            },
            |(slot, keep_one, mean_keep, lb_sq, temporal), &(m, accel)| {
                let track = ego_track(slot, ego, accel, &laterals[m], ego_size, &grid, config);
                let mut keep_all = vec![1.0f64; n];
                let mut no_collision = 1.0;
                for draws in &per_vehicle {
                    mean_keep.iter_mut().for_each(|v| *v = 0.0);
                    let mut hits = 0usize;
                    for other in draws {
                        let hit = time_to_collision(&grid, track, other, &ctx.ttc);
                        hits += usize::from(hit.is_some());
                        let temporal: &[f32] = match hit {
                            None => &ctx.temporal_no_contact,
                            Some(t) => {
                                temporal_terms(&ctx.weights, t, &ctx.times_s, temporal);
                                temporal
                            }
                        };
                        keep_one.iter_mut().for_each(|v| *v = 1.0);
                        accumulate_pair(&ctx.weights, track, other, temporal, keep_one, lb_sq);
                        for (a, &k) in mean_keep.iter_mut().zip(keep_one.iter()) {
                            *a += k;
                        }
                    }
                    let k = draws.len() as f64;
                    for (a, &s) in keep_all.iter_mut().zip(mean_keep.iter()) {
                        *a *= f64::from(s) / k;
                    }
                    no_collision *= 1.0 - hits as f64 / k;
                }
                let row: Vec<f64> = keep_all
                    .iter()
                    .map(|&k| (1.0 - k).clamp(0.0, 1.0))
                    .collect();
                (row, 1.0 - no_collision)
            },
        )
        .collect();
    let mut maps: Vec<RiskMap> = targets
        .iter()
        .map(|t| RiskMap {
            lateral: t.lateral,
            target_y_m: t.target_y_m,
            risk: Vec::with_capacity(accels.len() * n),
            n_times: n,
        })
        .collect();
    let mut expected_max_risk = Vec::with_capacity(results.len());
    let mut collision_probability = Vec::with_capacity(results.len());
    for ((m, _), (row, p)) in jobs.iter().zip(results) {
        expected_max_risk.push(row.iter().copied().fold(0.0, f64::max));
        maps[*m].risk.extend_from_slice(&row);
        collision_probability.push(p);
    }
    Ok(ExpectedAssessment {
        samples: samples.len(),
        maps,
        expected_max_risk,
        collision_probability,
    })
}

/// Index of the recommended candidate (see [`assess`]); 0 for an empty list.
pub fn recommend(candidates: &[CandidateRisk], tie_tolerance: f64) -> usize {
    let lowest = candidates
        .iter()
        .map(|c| c.max_risk)
        .fold(f64::INFINITY, f64::min);
    let rank = |c: &CandidateRisk| {
        let lateral = match c.lateral {
            Lateral::Keep => 0u8,
            Lateral::Left => 1,
            Lateral::Right => 2,
        };
        (lateral, c.accel_mps2.abs(), c.accel_mps2 > 0.0)
    };
    candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| c.max_risk <= lowest + tie_tolerance)
        .min_by(|(_, a), (_, b)| {
            let (ra, rb) = (rank(a), rank(b));
            ra.0.cmp(&rb.0)
                .then(ra.1.total_cmp(&rb.1))
                .then(ra.2.cmp(&rb.2))
        })
        .map_or(0, |(k, _)| k)
}

/// A lateral quintic sampled on the time grid.
struct LateralTable {
    quintic: Quintic,
    y_m: Vec<f64>,
    vy_mps: Vec<f64>,
    /// |lateral acceleration| bound over each sub-step (0 after the last sample), m/s².
    accel_bound_mps2: Vec<f64>,
}

impl LateralTable {
    fn new(quintic: Quintic, grid: &TimeGrid) -> Self {
        let n = grid.len();
        let (mut y_m, mut vy_mps, mut accel_bound_mps2) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for j in 0..n {
            let t = grid.time_s(j);
            let (y, vy, _) = quintic.eval(t);
            y_m.push(y);
            vy_mps.push(vy);
            accel_bound_mps2.push(if j + 1 < n {
                quintic.accel_bound_mps2(t, grid.time_s(j + 1))
            } else {
                0.0
            });
        }
        Self {
            quintic,
            y_m,
            vy_mps,
            accel_bound_mps2,
        }
    }
}

struct Context<'a> {
    grid: TimeGrid,
    times_s: Vec<f64>,
    weights: RiskWeights,
    ttc: TtcParams,
    others: &'a PreparedOthers,
    /// The temporal term over the grid for a vehicle that does not collide (TTC = t_f); most
    /// pairs share it.
    temporal_no_contact: Vec<f32>,
}

/// Per-thread buffers of [`Context::evaluate`], one value per grid sample. The per-sample
/// risk arithmetic runs in f32 (four lanes per SSE register): risks are in [0, 1] and need
/// about 1e-6, not 1e-16 (`maps_match_the_formula_evaluated_directly` checks 1e-5 against an
/// f64 evaluation with libm).
#[derive(Default)]
struct Scratch {
    keep: Vec<f32>,
    temporal: Vec<f32>,
    lb_sq_m2: Vec<f32>,
    candidates: Vec<usize>,
}

impl<'a> Context<'a> {
    fn new(grid: TimeGrid, config: &RiskConfig, others: &'a PreparedOthers) -> Self {
        let weights = RiskWeights::new(config);
        let times_s = grid.times_s();
        let mut temporal_no_contact = Vec::new();
        temporal_terms(
            &weights,
            grid.horizon_s(),
            &times_s,
            &mut temporal_no_contact,
        );
        Self {
            grid,
            times_s,
            weights,
            ttc: TtcParams {
                tolerance_s: config.ttc_tolerance_s,
                contact_tolerance_m: config.contact_tolerance_m,
            },
            others,
            temporal_no_contact,
        }
    }

    /// Union risk over the time grid and the per-vehicle summaries of one candidate.
    fn evaluate(
        &self,
        ego: &Track<EgoCandidate>,
        scratch: &mut Scratch,
    ) -> (Vec<f64>, Vec<VehicleRisk>) {
        let grid = &self.grid;
        let n = grid.len();
        let w = &self.weights;
        let Scratch {
            keep,
            temporal,
            lb_sq_m2,
            candidates,
        } = scratch;
        // Π (1 - risk_i(t_j)), accumulated vehicle by vehicle.
        keep.clear();
        keep.resize(n, 1.0);
        lb_sq_m2.resize(n, 0.0);
        let mut vehicles = Vec::with_capacity(self.others.tracks.len());
        for (other, &id) in self.others.tracks.iter().zip(&self.others.ids) {
            let hit = time_to_collision(grid, ego, other, &self.ttc);
            let ttc_s = hit.unwrap_or(grid.horizon_s());
            let temporal: &[f32] = match hit {
                None => &self.temporal_no_contact,
                Some(t) => {
                    temporal_terms(w, t, &self.times_s, temporal);
                    temporal
                }
            };
            // Exponents of the spatial term, and the squared margin norm (a lower bound of
            // the squared distance) at each sample.
            accumulate_pair(w, ego, other, temporal, keep, lb_sq_m2);
            let min_distance_m = if hit.is_some() {
                0.0
            } else {
                min_distance(ego, other, lb_sq_m2, candidates)
            };
            vehicles.push(VehicleRisk {
                id,
                ttc_s,
                collides: hit.is_some(),
                min_distance_m,
            });
        }
        let row = keep.iter().map(|&k| 1.0 - f64::from(k)).collect();
        (row, vehicles)
    }
}

/// `w_ttc exp(-TTC²/(2σ1²)) exp(-(t_j - TTC)²/(2σ2²))` for every grid time into `out`.
fn temporal_terms(w: &RiskWeights, ttc_s: f64, times_s: &[f64], out: &mut Vec<f32>) {
    let factor = w.ttc_factor(ttc_s);
    out.clear();
    out.extend(times_s.iter().map(|t| {
        let dt = t - ttc_s;
        (factor * exp_neg(-dt * dt * w.inv_2s2_sq)) as f32
    }));
}

/// One vehicle's contribution at every sample: `keep[j] *= 1 - risk_i(t_j)`, with the
/// spatial term from the margins on the ego's axes (the arithmetic of [`margins_obb_obb`],
/// written over arrays so that it vectorises) and `temporal[j]` the temporal term; also stores
/// the squared margin norm, a lower bound of the squared box distance.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
fn accumulate_pair(
    w: &RiskWeights,
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    temporal: &[f32],
    keep: &mut [f32],
    lb_sq_m2: &mut [f32],
) {
    let n = keep.len();
    let (ex, ey, eux, euy) = (
        &ego.soa.x_m[..n],
        &ego.soa.y_m[..n],
        &ego.soa.ux[..n],
        &ego.soa.uy[..n],
    );
    let (ox, oy, oux, ouy) = (
        &other.soa.x_m[..n],
        &other.soa.y_m[..n],
        &other.soa.ux[..n],
        &other.soa.uy[..n],
    );
    let (temporal, lb_sq_m2) = (&temporal[..n], &mut lb_sq_m2[..n]);
    // The arrays are relative to each track's origin; the offset between the origins is
    // taken once, in f64.
    let off_x = (other.soa.origin_m[0] - ego.soa.origin_m[0]) as f32;
    let off_y = (other.soa.origin_m[1] - ego.soa.origin_m[1]) as f32;
    let (le, we) = (ego.half_length_m as f32, ego.half_width_m as f32);
    let (lo, wo) = (other.half_length_m as f32, other.half_width_m as f32);
    let (k3, k4) = (w.inv_2s3_sq as f32, w.inv_2s4_sq as f32);
    let w_mdm = w.weight_mdm as f32;
    for j in 0..n {
        let (ca, sa, cb, sb) = (eux[j], euy[j], oux[j], ouy[j]);
        let c = (ca * cb + sa * sb).abs();
        let s = (ca * sb - sa * cb).abs();
        let dx = (ox[j] - ex[j]) + off_x;
        let dy = (oy[j] - ey[j]) + off_y;
        let tx = ca * dx + sa * dy;
        let ty = ca * dy - sa * dx;
        let mx = (tx.abs() - (le + lo * c + wo * s)).max(0.0);
        let my = (ty.abs() - (we + lo * s + wo * c)).max(0.0);
        let (mx2, my2) = (mx * mx, my * my);
        let spatial = exp_neg_f32(-(mx2 * k3 + my2 * k4));
        // Clamped so that rounding can never push a factor below 0 (a risk above 1).
        keep[j] *= (1.0 - (temporal[j] + w_mdm * spatial)).max(0.0);
        lb_sq_m2[j] = mx2 + my2;
    }
}

/// Smallest box distance over the grid samples (to 1e-6 relative), starting from the sample
/// with the smallest lower bound (`lb_sq_m2`: squared margin norms) and visiting only samples
/// whose bound can still beat it; `candidates` is a reusable buffer. Only for pairs that never
/// touch.
fn min_distance(
    ego: &Track<EgoCandidate>,
    other: &Track<OtherMotion>,
    lb_sq_m2: &[f32],
    candidates: &mut Vec<usize>,
) -> f64 {
    let dist = |j: usize| distance_disjoint_obb_obb(&ego.obb_at_sample(j), &other.obb_at_sample(j));
    let (mut start, mut min_lb_sq) = (0, f32::INFINITY);
    for (j, &v) in lb_sq_m2.iter().enumerate() {
        if v < min_lb_sq {
            (start, min_lb_sq) = (j, v);
        }
    }
    // For parallel boxes (the common case of two cars along the lanes) the margins' norm is
    // the distance itself; evaluated again in f64.
    let (ua, ub) = (ego.samples[start].axis, other.samples[start].axis);
    if (ua[0] * ub[1] - ua[1] * ub[0]).abs() <= 1e-12 {
        let m = margins_obb_obb(&ego.obb_at_sample(start), &other.obb_at_sample(start));
        let (x, y) = (m.longitudinal_m, m.lateral_m);
        return (x * x + y * y).sqrt();
    }
    let mut best = dist(start);
    // The single-precision bounds are deflated by 1e-5 so that rounding cannot make them
    // exceed the distance. When the bound (nearly) meets the distance found, no other sample
    // can be closer by more than that, and the scan is skipped.
    let deflate = 1.0 - 1e-5;
    let best_sq = best * best;
    if best_sq <= f64::from(min_lb_sq) * deflate * (1.0 + 1e-6) {
        return best;
    }
    // Collect first, then measure: keeps the scan free of calls (and register spills).
    candidates.clear();
    candidates.extend(
        (0..lb_sq_m2.len()).filter(|&j| f64::from(lb_sq_m2[j]) * deflate < best_sq && j != start),
    );
    for &j in candidates.iter() {
        if f64::from(lb_sq_m2[j]) * deflate < best * best {
            best = best.min(dist(j));
        }
    }
    best
}
