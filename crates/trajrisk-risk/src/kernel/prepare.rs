//! What the kernel is given, prepared once: the other vehicles' tracks (per scene or per
//! draw), the ego's lateral profiles sampled once per target and its candidate tracks filled
//! from them, the ego's envelope and the relevance filter's verdict.

use trajrisk_core::scene::Scene;

use crate::candidate::{EgoCandidate, Quintic};
use crate::config::RiskConfig;
use crate::reach::EgoEnvelope;
use crate::spline::CubicSpline2;
use crate::track::{OtherMotion, StateArrays, TimeGrid, Track};

/// The other vehicles of a scene, prepared once and shared by every candidate.
#[derive(Debug, Clone)]
pub struct PreparedOthers {
    pub(crate) ids: Vec<u64>,
    /// Whether the scene marks the vehicle as occupying a lane-adjacency slot.
    pub(crate) in_slot: Vec<bool>,
    pub(crate) tracks: Vec<Track<OtherMotion>>,
}

impl PreparedOthers {
    /// Splines (or constant velocity) through every vehicle's predictions, sampled on `grid`.
    pub fn new(scene: &Scene, config: &RiskConfig, grid: &TimeGrid) -> Self {
        let mut ids = Vec::with_capacity(scene.others.len());
        let mut in_slot = Vec::with_capacity(scene.others.len());
        let mut tracks = Vec::with_capacity(scene.others.len());
        let mut arrays = StateArrays::default();
        for other in &scene.others {
            let p0 = [other.state.x_m, other.state.y_m];
            let v0 = [other.state.vx_mps, other.state.vy_mps];
            // A vehicle with modes moves along its most probable one.
            let spline = other.most_probable_path().and_then(|pts| {
                let mut knots = Vec::with_capacity(pts.len() + 1);
                knots.push(p0);
                knots.extend_from_slice(pts);
                CubicSpline2::new(scene.step_s, &knots, v0)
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
            in_slot.push(other.slot.is_some());
            tracks.push(Track::new_in(
                motion,
                size.length_m,
                size.width_m,
                grid,
                config.heading_hold_speed_mps,
                &mut arrays,
            ));
        }
        Self {
            ids,
            in_slot,
            tracks,
        }
    }
}

/// The lateral profiles (shared by every a_x, so sampled once per target) and the candidate
/// list `(target index, a_x)`, map by map and a_x ascending.
pub(crate) fn candidate_grid(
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
                ego.state.y_m,
                ego.state.vy_mps,
                ego.state.ay_mps2,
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

/// A reusable ego track and the state arrays it is filled from (one per thread).
#[derive(Default)]
pub(crate) struct EgoSlot {
    track: Option<Track<EgoCandidate>>,
    state: StateArrays,
}

/// The ego candidate with acceleration `accel` and lateral profile `table`, sampled on the grid
/// into the reusable `slot`: the lateral state comes from the table, the longitudinal one is
/// evaluated array-wise, and the track's bounds follow (see [`Track::reset_from`]).
pub(crate) fn ego_track<'t>(
    slot: &'t mut EgoSlot,
    ego: &trajrisk_core::scene::SceneEgo,
    accel: f64,
    table: &LateralTable,
    ego_size: trajrisk_core::VehicleSize,
    grid: &TimeGrid,
    config: &RiskConfig,
) -> &'t Track<EgoCandidate> {
    let motion = EgoCandidate::new(ego.state.x_m, ego.state.vx_mps, accel, table.quintic);
    let EgoSlot { track, state } = slot;
    let track = match track {
        Some(track) => track,
        None => track.insert(Track::new(
            motion,
            ego_size.length_m,
            ego_size.width_m,
            grid,
            config.heading_hold_speed_mps,
        )),
    };
    state.prepare(grid);
    longitudinal_state(&motion, state);
    state.cy.copy_from_slice(&table.y_m);
    state.vy.copy_from_slice(&table.vy_mps);
    state.ay.copy_from_slice(&table.accel_bound_mps2);
    track.reset_from(motion, grid, state);
    track
}

/// x, v_x and the |a_x| bound of `motion` at every grid time into `state` (the arithmetic of
/// [`EgoCandidate::longitudinal`] and [`crate::candidate::Motion::accel_bounds_mps2`], per
/// array so that it vectorises).
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
fn longitudinal_state(motion: &EgoCandidate, state: &mut StateArrays) {
    let n = state.times_s.len();
    let (times, x, vx, ax) = (
        &state.times_s[..n],
        &mut state.cx[..n],
        &mut state.vx[..n],
        &mut state.ax[..n],
    );
    let abs_a = motion.accel_mps2.abs();
    for j in 0..n {
        let t = times[j];
        let (xj, vj) = motion.longitudinal(t);
        x[j] = xj;
        vx[j] = vj;
        ax[j] = if t >= motion.stop_s { 0.0 } else { abs_a };
    }
}

/// A lateral quintic sampled on the time grid.
pub(crate) struct LateralTable {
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

/// The ego's envelope over every candidate (see [`crate::reach`]).
pub(crate) fn ego_envelope(
    scene: &Scene,
    config: &RiskConfig,
    laterals: &[LateralTable],
    grid: &TimeGrid,
) -> EgoEnvelope {
    let ego = &scene.ego;
    let size = ego.size_or(config.default_size);
    let x_at = |a: f64, t: f64| {
        let q = laterals.first().map_or(
            Quintic::new(ego.state.y_m, 0.0, 0.0, ego.state.y_m, scene.horizon_s),
            |l| l.quintic,
        );
        EgoCandidate::new(ego.state.x_m, ego.state.vx_mps, a, q)
            .longitudinal(t)
            .0
    };
    let lateral: Vec<(&[f64], &[f64])> = laterals
        .iter()
        .map(|l| (l.y_m.as_slice(), l.accel_bound_mps2.as_slice()))
        .collect();
    EgoEnvelope::new(
        grid,
        (config.accel_min_mps2, config.accel_max_mps2),
        x_at,
        &lateral,
        0.5 * size.length_m.hypot(size.width_m),
    )
}

/// Indices of the vehicles in the union: every vehicle in a slot, and every other one that
/// some candidate could reach in any of `motions` (the scene's own, or its draws).
pub(crate) fn relevant_vehicles(
    envelope: &EgoEnvelope,
    motions: &[&PreparedOthers],
    grid: &TimeGrid,
    config: &RiskConfig,
) -> (Vec<usize>, Vec<usize>) {
    let Some(first) = motions.first() else {
        return (Vec::new(), Vec::new());
    };
    (0..first.tracks.len()).partition(|&i| {
        first.in_slot[i]
            || motions
                .iter()
                .any(|m| envelope.can_reach(&m.tracks[i], grid, config.contact_tolerance_m))
    })
}
