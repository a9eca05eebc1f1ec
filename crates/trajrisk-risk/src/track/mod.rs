//! Motions sampled on the risk time grid, with the bounds the continuous TTC needs.
//!
//! Heading rule: a box points along its velocity; when the speed is below the hold speed the
//! heading is held at its value at the last grid sample (at or before the current time) where
//! the speed was at least the hold speed, or along the road (+x) if there was none. Boxes are
//! symmetric, so heading and its opposite give the same box.

use crate::candidate::Motion;
use crate::obb::Obb;
use crate::spline::CubicSpline2;

mod arrays;
pub(crate) use arrays::StateArrays;
use arrays::fill_arrays;
pub use arrays::{SoaChunk, SoaPoses};

/// Uniform time grid `t_j = j step_s` for `j = 0..n_steps`, the last point being the horizon
/// itself (s since t0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeGrid {
    step_s: f64,
    inv_step: f64,
    horizon_s: f64,
    n_steps: usize,
}

impl TimeGrid {
    /// A grid over `[0, horizon_s]` with steps of `step_s` (the last one shorter when the
    /// horizon is not a whole number of steps). Both must be positive.
    pub fn new(step_s: f64, horizon_s: f64) -> Self {
        debug_assert!(step_s > 0.0 && horizon_s > 0.0);
        let n_steps = ((horizon_s / step_s) - 1e-9).ceil().max(1.0) as usize;
        Self {
            step_s,
            inv_step: 1.0 / step_s,
            horizon_s,
            n_steps,
        }
    }

    /// A grid of `n_steps` whole steps of `step_s` (positive; at least one step): the horizon
    /// is `n_steps step_s`, as for trajectories sampled every `step_s`.
    ///
    /// ```
    /// use trajrisk_risk::track::TimeGrid;
    /// let g = TimeGrid::from_steps(0.1, 30);
    /// assert_eq!((g.len(), g.horizon_s()), (31, 30.0 * 0.1));
    /// ```
    pub fn from_steps(step_s: f64, n_steps: usize) -> Self {
        debug_assert!(step_s > 0.0 && n_steps >= 1);
        Self {
            step_s,
            inv_step: 1.0 / step_s,
            horizon_s: n_steps as f64 * step_s,
            n_steps,
        }
    }

    /// The step between samples, s (the last one shorter when the horizon is not a whole
    /// number of steps).
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Number of sub-steps (samples minus one).
    pub fn n_steps(&self) -> usize {
        self.n_steps
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.n_steps + 1
    }

    /// Always false: a grid has at least two samples.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Horizon, s.
    pub fn horizon_s(&self) -> f64 {
        self.horizon_s
    }

    /// Time of sample `j`, s.
    #[inline]
    pub fn time_s(&self, j: usize) -> f64 {
        if j >= self.n_steps {
            self.horizon_s
        } else {
            j as f64 * self.step_s
        }
    }

    /// All sample times, s.
    pub fn times_s(&self) -> Vec<f64> {
        (0..self.len()).map(|j| self.time_s(j)).collect()
    }

    /// The sub-step `[t_j, t_j+1)` containing `t_s` (the last one for `t_s >= horizon`).
    #[inline]
    pub fn step_index(&self, t_s: f64) -> usize {
        ((t_s * self.inv_step).max(0.0) as usize).min(self.n_steps - 1)
    }

    /// The last sample index whose time is at most `t_s`.
    #[inline]
    pub fn last_index_at_or_before(&self, t_s: f64) -> usize {
        if t_s >= self.horizon_s {
            return self.n_steps;
        }
        let mut j = ((t_s * self.inv_step).max(0.0) as usize).min(self.n_steps);
        // The product is within a few ulps of the quotient, so the walks below take a step
        // at most, and rarely: each is entered only after a first step's test, which keeps
        // the compiler's vectorised form of the loops (costly to set up) off the usual path.
        if j > 0 && self.time_s(j) > t_s {
            j -= 1;
            while j > 0 && self.time_s(j) > t_s {
                j -= 1;
            }
        } else if j < self.n_steps && self.time_s(j + 1) <= t_s {
            j += 1;
            while j < self.n_steps && self.time_s(j + 1) <= t_s {
                j += 1;
            }
        }
        j
    }
}

/// A motion's state at one grid sample and its bounds over the following sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Box centre, m.
    pub centre_m: [f64; 2],
    /// Velocity, m/s.
    pub velocity_mps: [f64; 2],
    /// Unit heading (after the hold rule).
    pub axis: [f64; 2],
    /// Bound of |acceleration| over `[t_j, t_j+1]`, m/s².
    pub accel_bound_mps2: f64,
    /// Bound of the heading's turn rate over `[t_j, t_j+1]`, rad/s; infinite where the heading
    /// may jump (the speed may cross the hold speed upwards).
    pub turn_rate_bound_radps: f64,
    /// Largest `accel_bound_mps2` from this sample to the horizon, m/s².
    pub accel_bound_ahead_mps2: f64,
    /// Largest `turn_rate_bound_radps` from this sample to the horizon, rad/s.
    pub turn_rate_bound_ahead_radps: f64,
}

/// A motion of a box of given size, sampled on a grid.
#[derive(Debug, Clone)]
pub struct Track<M> {
    /// The continuous motion.
    pub motion: M,
    /// One sample per grid point.
    pub samples: Vec<Sample>,
    /// The samples' centres and axes as separate arrays (x, y, axis x, axis y), for loops
    /// that the compiler vectorises.
    pub soa: SoaPoses,
    /// Half length, m.
    pub half_length_m: f64,
    /// Half width, m.
    pub half_width_m: f64,
    /// Circumradius, m.
    pub radius_m: f64,
    /// Largest `accel_bound_mps2` over the samples, m/s².
    pub max_accel_mps2: f64,
    /// Largest `turn_rate_bound_radps` over the samples, rad/s (may be infinite).
    pub max_turn_rate_radps: f64,
    /// Below this speed the heading is held, m/s.
    pub hold_speed_mps: f64,
}

impl<M: Motion> Track<M> {
    /// Samples `motion` on `grid`.
    pub fn new(
        motion: M,
        length_m: f64,
        width_m: f64,
        grid: &TimeGrid,
        hold_speed_mps: f64,
    ) -> Self {
        let mut arrays = StateArrays::default();
        Self::new_in(motion, length_m, width_m, grid, hold_speed_mps, &mut arrays)
    }

    /// [`Track::new`] with reusable state buffers (for callers that sample many motions).
    pub(crate) fn new_in(
        motion: M,
        length_m: f64,
        width_m: f64,
        grid: &TimeGrid,
        hold_speed_mps: f64,
        arrays: &mut StateArrays,
    ) -> Self {
        let mut track = Self {
            motion,
            samples: Vec::with_capacity(grid.len()),
            soa: SoaPoses::default(),
            half_length_m: 0.5 * length_m,
            half_width_m: 0.5 * width_m,
            radius_m: 0.5 * length_m.hypot(width_m),
            max_accel_mps2: 0.0,
            max_turn_rate_radps: 0.0,
            hold_speed_mps,
        };
        track.resample(grid, arrays);
        track
    }

    /// Replaces the motion and resamples, reusing the buffers.
    pub fn reset(&mut self, motion: M, grid: &TimeGrid) {
        self.motion = motion;
        self.resample(grid, &mut StateArrays::default());
    }

    /// Replaces the motion and fills the samples from `state(j, t_j)`, which returns the
    /// centre (m), velocity (m/s) and the |a_x|, |a_y| bounds over `[t_j, t_j+1]` (m/s²) and
    /// must agree with the motion (it exists so that callers can share precomputed parts).
    pub fn reset_with(
        &mut self,
        motion: M,
        grid: &TimeGrid,
        state: impl FnMut(usize, f64) -> ([f64; 2], [f64; 2], [f64; 2]),
    ) {
        self.motion = motion;
        let mut arrays = StateArrays::default();
        arrays.collect(grid, state);
        self.fill_from(grid, &mut arrays);
    }

    /// Replaces the motion and fills the samples from `arrays` (see [`StateArrays`]), whose
    /// state must agree with the motion; its derived buffers are reused.
    pub(crate) fn reset_from(&mut self, motion: M, grid: &TimeGrid, arrays: &mut StateArrays) {
        self.motion = motion;
        self.fill_from(grid, arrays);
    }

    fn resample(&mut self, grid: &TimeGrid, arrays: &mut StateArrays) {
        let motion = &self.motion;
        arrays.collect(grid, |j, t| {
            let (c, v) = motion.kinematics(t);
            let a = if j < grid.n_steps() {
                motion.accel_bounds_mps2(t, grid.time_s(j + 1))
            } else {
                [0.0, 0.0]
            };
            (c, v, a)
        });
        self.fill_from(grid, arrays);
    }

    /// Fills the samples and their single-precision arrays from the state at every sample:
    /// the heading-hold and turn-rate rules of the module docs, evaluated array by array so
    /// that the per-sample arithmetic vectorises (the ego's track is refilled per candidate).
    fn fill_from(&mut self, grid: &TimeGrid, st: &mut StateArrays) {
        st.prepare_derived(grid);
        let (a, w) = fill_arrays(
            self.hold_speed_mps,
            self.radius_m,
            st,
            &mut self.samples,
            &mut self.soa,
        );
        self.max_accel_mps2 = a;
        self.max_turn_rate_radps = w;
    }

    /// The box at sample `j`.
    #[inline]
    pub fn obb_at_sample(&self, j: usize) -> Obb {
        let s = &self.samples[j];
        Obb {
            centre_m: s.centre_m,
            axis: s.axis,
            half_length_m: self.half_length_m,
            half_width_m: self.half_width_m,
        }
    }

    /// The box and velocity (m/s) at any time `t_s` in the grid's span.
    #[inline]
    pub fn pose_at(&self, grid: &TimeGrid, t_s: f64) -> (Obb, [f64; 2]) {
        let (centre_m, v) = self.motion.kinematics(t_s);
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        let axis = if speed >= self.hold_speed_mps && speed > 0.0 {
            [v[0] / speed, v[1] / speed]
        } else {
            self.samples[grid.step_index(t_s)].axis
        };
        (
            Obb {
                centre_m,
                axis,
                half_length_m: self.half_length_m,
                half_width_m: self.half_width_m,
            },
            v,
        )
    }
}

/// Motion of another vehicle: a spline through its predicted positions, or constant velocity
/// when the scene has no prediction for it.
#[derive(Debug, Clone, PartialEq)]
pub enum OtherMotion {
    /// Constant velocity from the state at t0.
    ConstantVelocity {
        /// Position at t0, m.
        position_m: [f64; 2],
        /// Velocity, m/s.
        velocity_mps: [f64; 2],
    },
    /// Cubic spline through the current and predicted positions.
    Spline(CubicSpline2),
}

impl Motion for OtherMotion {
    #[inline]
    fn kinematics(&self, t_s: f64) -> ([f64; 2], [f64; 2]) {
        match self {
            OtherMotion::ConstantVelocity {
                position_m: p,
                velocity_mps: v,
            } => ([p[0] + v[0] * t_s, p[1] + v[1] * t_s], *v),
            OtherMotion::Spline(s) => s.position_velocity(t_s),
        }
    }

    fn accel_bounds_mps2(&self, t_a: f64, t_b: f64) -> [f64; 2] {
        match self {
            OtherMotion::ConstantVelocity { .. } => [0.0, 0.0],
            OtherMotion::Spline(s) => s.accel_bounds_mps2(t_a, t_b),
        }
    }
}

#[cfg(test)]
mod tests;
