//! The relevance filter: which other vehicles could touch the ego at all within the horizon.
//!
//! The union of eq. 21 runs over the ego's local traffic context (the vehicles a scene marks
//! with a lane-adjacency `slot`, the paper's 11 surrounding vehicles) and over every other
//! vehicle that could reach the ego. "Could reach" is decided conservatively, for all
//! candidates at once: on every sub-step of the time grid, the region the ego can occupy under
//! any candidate (a_x anywhere in the configured range, any of the lateral targets) is bounded
//! by an axis-aligned box, and so is the other vehicle's (its own motion, whose acceleration
//! bound over the sub-step the track already carries); each box is padded by its
//! circumradius, which bounds the extent of a box of any heading. When the two bounds are
//! apart on every sub-step, no candidate's box can touch the vehicle's box, so its TTC is
//! "no contact" for every candidate and leaving it out changes no TTC and no decision; its
//! spatial term (about `w_MDM exp(-d²/2σ3²)` at a longitudinal gap d) is dropped, which is
//! what "outside the local traffic context" means. Such vehicles are counted and reported.

use crate::candidate::Motion;
use crate::track::{TimeGrid, Track};

/// Per sub-step bounds of every point any ego candidate's box centre can occupy.
#[derive(Debug, Clone, PartialEq)]
pub struct EgoEnvelope {
    /// Per sub-step `[x_min, x_max, y_min, y_max]` of the ego's centre, m.
    bounds_m: Vec<[f64; 4]>,
    /// Circumradius of the ego's box, m.
    radius_m: f64,
}

impl EgoEnvelope {
    /// From the extreme candidates: the longitudinal position is monotone in a_x at any
    /// time (speed clamped at zero), so `x(a_min, t)` and `x(a_max, t)` bound it; between
    /// samples a motion with |x''| <= A leaves its chord by at most `A h² / 8`.
    ///
    /// `x_at(a, t)` is the candidate's longitudinal position; `lateral[m]` holds, per lateral
    /// target, the centre's y at every sample and the |lateral acceleration| bound over every
    /// sub-step.
    pub fn new(
        grid: &TimeGrid,
        accel_range_mps2: (f64, f64),
        x_at: impl Fn(f64, f64) -> f64,
        lateral: &[(&[f64], &[f64])],
        radius_m: f64,
    ) -> Self {
        let (a_min, a_max) = accel_range_mps2;
        let a_abs = a_min.abs().max(a_max.abs());
        let mut bounds_m = Vec::with_capacity(grid.n_steps());
        for j in 0..grid.n_steps() {
            let (t0, t1) = (grid.time_s(j), grid.time_s(j + 1));
            let h = t1 - t0;
            let pad_x = a_abs * h * h / 8.0;
            let x_min = x_at(a_min, t0).min(x_at(a_min, t1)) - pad_x;
            let x_max = x_at(a_max, t0).max(x_at(a_max, t1)) + pad_x;
            let (mut y_min, mut y_max) = (f64::INFINITY, f64::NEG_INFINITY);
            for (y_m, accel_bound) in lateral {
                let pad_y = accel_bound[j] * h * h / 8.0;
                y_min = y_min.min(y_m[j].min(y_m[j + 1]) - pad_y);
                y_max = y_max.max(y_m[j].max(y_m[j + 1]) + pad_y);
            }
            bounds_m.push([x_min, x_max, y_min, y_max]);
        }
        Self { bounds_m, radius_m }
    }

    /// Whether `other`'s box could touch some candidate's box on some sub-step (`slack_m`
    /// is added to the separation, e.g. the contact tolerance).
    pub fn can_reach<M: Motion>(&self, other: &Track<M>, grid: &TimeGrid, slack_m: f64) -> bool {
        let reach = self.radius_m + other.radius_m + slack_m;
        self.bounds_m.iter().enumerate().any(|(j, e)| {
            let (a, b) = (&other.samples[j], &other.samples[j + 1]);
            let h = grid.time_s(j + 1) - grid.time_s(j);
            let pad = a.accel_bound_mps2 * h * h / 8.0 + reach;
            let (ox_min, ox_max) = (
                a.centre_m[0].min(b.centre_m[0]) - pad,
                a.centre_m[0].max(b.centre_m[0]) + pad,
            );
            let (oy_min, oy_max) = (
                a.centre_m[1].min(b.centre_m[1]) - pad,
                a.centre_m[1].max(b.centre_m[1]) + pad,
            );
            ox_min <= e[1] && e[0] <= ox_max && oy_min <= e[3] && e[2] <= oy_max
        })
    }
}
