//! The surrogate safety measures of one vehicle at one instant, from the recorded states only:
//! the same-lane gap and headways as highD defines its `dhw`, `thw` and `ttc` columns, and the
//! first contact and smallest distance of the oriented boxes when every vehicle keeps its
//! velocity.
//!
//! Conventions: road frame (x along the driving direction, y to the driver's left), box
//! centres, metres and seconds. A box moving at constant velocity keeps the heading of its
//! velocity (`atan2(vy, vx)`), or the road's direction below [`HEADING_SPEED_MPS`], so the
//! relative motion of two boxes is a translation and their distance a convex function of time.

use trajrisk_core::{VehicleSize, VehicleState};
use trajrisk_risk::obb::distance_obb_obb;
use trajrisk_risk::sampled::{SampledTrajectory, contact_sampled};
use trajrisk_risk::ttc::TtcParams;

/// Below this speed a box keeps the road's direction instead of its velocity's, m/s.
pub const HEADING_SPEED_MPS: f64 = 0.5;

/// Golden-section steps of the minimum-distance search: the bracket shrinks to
/// `horizon_s * 0.618^60` (below 1e-12 s for a 5 s horizon).
const GOLDEN_STEPS: usize = 60;

/// The gap and headways to the vehicle ahead in the same lane, as highD defines its columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Headway {
    /// Distance headway: the leader's rear bumper minus the own front bumper along the
    /// driving direction, m (negative when the boxes overlap along x, as in highD).
    pub dhw_m: f64,
    /// Time headway `dhw / vx`, s; `None` when the vehicle does not move forward.
    pub thw_s: Option<f64>,
    /// One-dimensional time to collision `dhw / (vx - vx_leader)`, s; `None` when not closing
    /// in (negative when closing on an overlapping leader, as in highD).
    pub ttc_1d_s: Option<f64>,
    /// Deceleration needed to match the leader's speed before the gap closes,
    /// `(vx - vx_leader)² / (2 dhw)`, m/s²; `None` when not closing in or the gap is not
    /// positive.
    pub drac_mps2: Option<f64>,
}

/// The headway measures of a vehicle (`own`, `own_length_m`) behind `leader`.
///
/// ```
/// use trajrisk::core::VehicleState;
/// use trajrisk::screen::measures::headway;
/// let own = VehicleState { x_m: 0.0, vx_mps: 30.0, ..Default::default() };
/// let lead = VehicleState { x_m: 24.5, vx_mps: 20.0, ..Default::default() };
/// // Bumper to bumper: 24.5 - 2.5 - 2.0 = 20 m; 10 m/s closing: 2 s; 100 / 40 = 2.5 m/s².
/// let h = headway(&own, 5.0, &lead, 4.0);
/// assert_eq!((h.dhw_m, h.ttc_1d_s, h.drac_mps2), (20.0, Some(2.0), Some(2.5)));
/// ```
pub fn headway(
    own: &VehicleState,
    own_length_m: f64,
    leader: &VehicleState,
    leader_length_m: f64,
) -> Headway {
    let dhw_m = (leader.x_m - 0.5 * leader_length_m) - (own.x_m + 0.5 * own_length_m);
    let closing_mps = own.vx_mps - leader.vx_mps;
    let closing = closing_mps > 0.0;
    Headway {
        dhw_m,
        thw_s: (own.vx_mps > 0.0).then(|| dhw_m / own.vx_mps),
        ttc_1d_s: closing.then(|| dhw_m / closing_mps),
        drac_mps2: (closing && dhw_m > 0.0).then(|| closing_mps * closing_mps / (2.0 * dhw_m)),
    }
}

/// A vehicle as the constant-velocity search sees it.
#[derive(Debug, Clone)]
pub struct CvBox {
    /// Its box at t0 and at the horizon (constant velocity and heading in between).
    pub trajectory: SampledTrajectory,
    /// Centre at t0, m.
    pub centre_m: [f64; 2],
    /// Velocity, m/s.
    pub velocity_mps: [f64; 2],
    /// Circumradius of the box, m.
    pub radius_m: f64,
}

impl CvBox {
    /// The box of a vehicle in `state` keeping its velocity for `horizon_s`; `None` when a
    /// value is not finite or the size is not positive.
    pub fn new(state: &VehicleState, size: &VehicleSize, horizon_s: f64) -> Option<Self> {
        let speed = state.vx_mps.hypot(state.vy_mps);
        let heading = if speed >= HEADING_SPEED_MPS {
            state.vy_mps.atan2(state.vx_mps)
        } else {
            0.0
        };
        let (l, w) = (size.length_m, size.width_m);
        let rows = [
            state.x_m,
            state.y_m,
            heading,
            l,
            w,
            state.x_m + state.vx_mps * horizon_s,
            state.y_m + state.vy_mps * horizon_s,
            heading,
            l,
            w,
        ];
        let trajectory = SampledTrajectory::from_rows(&rows, horizon_s).ok()?;
        Some(Self {
            trajectory,
            centre_m: [state.x_m, state.y_m],
            velocity_mps: [state.vx_mps, state.vy_mps],
            radius_m: 0.5 * l.hypot(w),
        })
    }

    /// A lower bound on the box distance to `other` over the horizon: the closest approach of
    /// the centres minus both circumradii (may be negative).
    pub fn distance_bound_m(&self, other: &CvBox) -> f64 {
        let horizon_s = self.trajectory.horizon_s();
        let c = [
            other.centre_m[0] - self.centre_m[0],
            other.centre_m[1] - self.centre_m[1],
        ];
        let v = [
            other.velocity_mps[0] - self.velocity_mps[0],
            other.velocity_mps[1] - self.velocity_mps[1],
        ];
        let vv = v[0] * v[0] + v[1] * v[1];
        let t = if vv > 0.0 {
            (-(c[0] * v[0] + c[1] * v[1]) / vv).clamp(0.0, horizon_s)
        } else {
            0.0
        };
        (c[0] + v[0] * t).hypot(c[1] + v[1] * t) - self.radius_m - other.radius_m
    }
}

/// What the constant-velocity search finds for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CvContact {
    /// First contact time of the boxes, s since t0 (at most the TTC tolerance late); `None`
    /// when they do not touch within the horizon.
    pub ttc_s: Option<f64>,
    /// Smallest box distance over `[0, horizon]`, m (0 when they touch).
    pub min_distance_m: f64,
}

/// First contact (the risk crate's continuous search on the two-sample trajectories) and the
/// smallest distance of two constant-velocity boxes (a golden-section search of the convex
/// distance over the horizon).
pub fn contact_cv(a: &CvBox, b: &CvBox, params: &TtcParams) -> CvContact {
    let ttc_s = contact_sampled(&a.trajectory, &b.trajectory, params)
        .ok()
        .and_then(|c| c.ttc_s);
    if ttc_s.is_some() {
        return CvContact {
            ttc_s,
            min_distance_m: 0.0,
        };
    }
    let d = |t: f64| distance_obb_obb(&a.trajectory.obb_at(t), &b.trajectory.obb_at(t));
    let inv_phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (0.0, a.trajectory.horizon_s());
    let (d_lo, d_hi) = (d(lo), d(hi));
    let mut x1 = hi - inv_phi * (hi - lo);
    let mut x2 = lo + inv_phi * (hi - lo);
    let (mut f1, mut f2) = (d(x1), d(x2));
    for _ in 0..GOLDEN_STEPS {
        if f1 <= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - inv_phi * (hi - lo);
            f1 = d(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + inv_phi * (hi - lo);
            f2 = d(x2);
        }
    }
    CvContact {
        ttc_s: None,
        min_distance_m: d_lo.min(d_hi).min(f1).min(f2),
    }
}

/// The earliest contact and the smallest distance of `own` with any of `others` (their keys
/// alongside), visiting the pairs in order of their distance bound and stopping where the
/// bound exceeds the best distance found: (ttc, key of that vehicle, smallest distance).
pub fn nearest_contact<K: Copy>(
    own: &CvBox,
    others: &[(K, &CvBox)],
    params: &TtcParams,
) -> (Option<(f64, K)>, Option<f64>) {
    let mut order: Vec<(f64, usize)> = others
        .iter()
        .enumerate()
        .map(|(i, (_, b))| (own.distance_bound_m(b), i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut first: Option<(f64, K)> = None;
    let mut best: Option<f64> = None;
    for (bound, i) in order {
        if best.is_some_and(|d| bound > d.max(params.contact_tolerance_m)) {
            break;
        }
        let (key, b) = others[i];
        let c = contact_cv(own, b, params);
        if let Some(t) = c.ttc_s
            && first.is_none_or(|(f, _)| t < f)
        {
            first = Some((t, key));
        }
        if best.is_none_or(|d| c.min_distance_m < d) {
            best = Some(c.min_distance_m);
        }
    }
    (first, best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(x_m: f64, y_m: f64, vx_mps: f64, vy_mps: f64) -> VehicleState {
        VehicleState {
            x_m,
            y_m,
            vx_mps,
            vy_mps,
            ..Default::default()
        }
    }

    const CAR: VehicleSize = VehicleSize {
        length_m: 4.0,
        width_m: 2.0,
    };

    #[test]
    fn headway_nulls_follow_the_definitions() {
        let own = state(0.0, 0.0, 20.0, 0.0);
        // Leader faster: no ttc, no drac; thw = 16 / 20.
        let h = headway(&own, 4.0, &state(20.0, 0.0, 25.0, 0.0), 4.0);
        assert_eq!((h.dhw_m, h.ttc_1d_s, h.drac_mps2), (16.0, None, None));
        assert!((h.thw_s.unwrap() - 0.8).abs() < 1e-12);
        // Overlapping leader, closing: negative ttc as highD, no drac.
        let h = headway(&own, 4.0, &state(3.0, 0.0, 10.0, 0.0), 4.0);
        assert_eq!(h.dhw_m, -1.0);
        assert!((h.ttc_1d_s.unwrap() + 0.1).abs() < 1e-12);
        assert_eq!(h.drac_mps2, None);
        // Standing still: no thw.
        let h = headway(
            &state(0.0, 0.0, 0.0, 0.0),
            4.0,
            &state(10.0, 0.0, 0.0, 0.0),
            4.0,
        );
        assert_eq!(h.thw_s, None);
    }

    #[test]
    fn rear_end_contact_at_the_gap_over_the_closing_speed() {
        // 16 m bumper to bumper, 8 m/s closing: 2 s.
        let a = CvBox::new(&state(0.0, 0.0, 30.0, 0.0), &CAR, 5.0).unwrap();
        let b = CvBox::new(&state(20.0, 0.0, 22.0, 0.0), &CAR, 5.0).unwrap();
        let c = contact_cv(&a, &b, &TtcParams::default());
        let t = c.ttc_s.unwrap();
        // At most the search's tolerance late; boxes within 1e-6 m count as touching, which
        // is 1.25e-7 s early at 8 m/s.
        assert!((2.0 - 1e-6..=2.0 + 1e-3).contains(&t), "{t}");
        assert_eq!(c.min_distance_m, 0.0);
    }

    #[test]
    fn passing_in_the_next_lane_gives_the_lateral_gap() {
        // Centres 3.5 m apart laterally, widths 2 m: 1.5 m when alongside (at 2.5 s).
        let a = CvBox::new(&state(0.0, 0.0, 30.0, 0.0), &CAR, 5.0).unwrap();
        let b = CvBox::new(&state(25.0, 3.5, 20.0, 0.0), &CAR, 5.0).unwrap();
        let c = contact_cv(&a, &b, &TtcParams::default());
        assert_eq!(c.ttc_s, None);
        assert!(
            (c.min_distance_m - 1.5).abs() < 1e-9,
            "{}",
            c.min_distance_m
        );
        // Far behind and slower: the distance only grows, the minimum is at t0 (36 m).
        let d = CvBox::new(&state(-40.0, 0.0, 20.0, 0.0), &CAR, 5.0).unwrap();
        let c = contact_cv(&a, &d, &TtcParams::default());
        assert!((c.min_distance_m - 36.0).abs() < 1e-9);
    }

    #[test]
    fn nearest_contact_matches_every_pair_searched() {
        // A brute-force oracle: every pair searched, earliest contact and smallest distance.
        let own = CvBox::new(&state(0.0, 0.0, 30.0, 0.3), &CAR, 5.0).unwrap();
        let mut boxes = Vec::new();
        for k in 0..40 {
            let x = -80.0 + 4.1 * k as f64;
            let y = [-3.6, 0.0, 3.6][k % 3] + 0.1 * (k % 5) as f64;
            let v = 18.0 + (k * 7 % 13) as f64;
            boxes.push(CvBox::new(&state(x, y, v, -0.2 * (k % 2) as f64), &CAR, 5.0).unwrap());
        }
        let others: Vec<(usize, &CvBox)> = boxes.iter().enumerate().collect();
        let params = TtcParams::default();
        let (first, best) = nearest_contact(&own, &others, &params);
        let all: Vec<CvContact> = boxes.iter().map(|b| contact_cv(&own, b, &params)).collect();
        let brute_first = all
            .iter()
            .enumerate()
            .filter_map(|(k, c)| c.ttc_s.map(|t| (t, k)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let brute_best = all
            .iter()
            .map(|c| c.min_distance_m)
            .fold(f64::MAX, f64::min);
        assert_eq!(first, brute_first);
        assert_eq!(best, Some(brute_best));
    }
}
