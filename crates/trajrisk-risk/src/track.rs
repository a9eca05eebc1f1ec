//! Motions sampled on the risk time grid, with the bounds the continuous TTC needs.
//!
//! Heading rule: a box points along its velocity; when the speed is below the hold speed the
//! heading is held at its value at the last grid sample (at or before the current time) where
//! the speed was at least the hold speed, or along the road (+x) if there was none. Boxes are
//! symmetric, so heading and its opposite give the same box.

use crate::candidate::Motion;
use crate::obb::Obb;
use crate::spline::CubicSpline2;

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
        while j > 0 && self.time_s(j) > t_s {
            j -= 1;
        }
        while j < self.n_steps && self.time_s(j + 1) <= t_s {
            j += 1;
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

/// Eight consecutive samples of a track (lane `l` of chunk `c` is sample `8 c + l`), one
/// array per quantity: the layout of the vectorised risk loop, which reads one chunk of each
/// track per iteration (eight lanes per AVX register).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SoaChunk {
    /// Centre x minus the origin, m.
    pub x_m: [f32; 8],
    /// Centre y minus the origin, m.
    pub y_m: [f32; 8],
    /// Axis x component.
    pub ux: [f32; 8],
    /// Axis y component.
    pub uy: [f32; 8],
    /// Velocity x, m/s.
    pub vx_mps: [f32; 8],
    /// Velocity y, m/s.
    pub vy_mps: [f32; 8],
    /// Per sub-step `[t_j, t_j+1]`: how far the box's projection on any fixed axis can move
    /// beyond what the velocity at t_j explains, `A h²/2 + min(r ω h, 2 r)` (acceleration
    /// bound A, turn-rate bound ω, circumradius r, step h), m; 0 at the last sample.
    pub slack_m: [f32; 8],
}

/// Centres, unit axes, velocities and slacks of a track's samples in single precision, for
/// the vectorised risk loop, in chunks of eight samples; the lanes after the last sample
/// repeat it. Centres are relative to `origin_m` (the first sample's centre), which keeps them
/// small: over a 5 s horizon they stay within a few hundred metres, where f32 resolves about
/// 3e-5 m.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SoaPoses {
    /// The centre the arrays are relative to, m.
    pub origin_m: [f64; 2],
    /// `ceil(samples / 8)` chunks.
    pub chunks: Vec<SoaChunk>,
}

impl SoaPoses {
    /// From the state arrays after [`fill_arrays`] derived the bounds and headings.
    #[inline(always)]
    fn fill(&mut self, st: &StateArrays) {
        let n = st.cx.len();
        if n == 0 {
            self.chunks.clear();
            return;
        }
        let origin = [st.cx[0], st.cy[0]];
        self.origin_m = origin;
        let n_chunks = n.div_ceil(8);
        self.chunks.resize(n_chunks, SoaChunk::default());
        // Field by field: whole chunks, then the last one padded with the last sample.
        #[inline(always)]
        fn put(
            chunks: &mut [SoaChunk],
            field: impl Fn(&mut SoaChunk) -> &mut [f32; 8],
            src: &[f64],
            f: impl Fn(f64) -> f32,
        ) {
            let (whole, rest) = src.as_chunks::<8>();
            for (chunk, xs) in chunks.iter_mut().zip(whole) {
                for (d, &x) in field(chunk).iter_mut().zip(xs) {
                    *d = f(x);
                }
            }
            if let (Some(chunk), Some(&x_last)) = (chunks.get_mut(whole.len()), src.last()) {
                for (l, d) in field(chunk).iter_mut().enumerate() {
                    *d = f(rest.get(l).copied().unwrap_or(x_last));
                }
            }
        }
        let chunks = &mut self.chunks;
        put(
            chunks,
            |c| &mut c.x_m,
            &st.cx[..n],
            |x| (x - origin[0]) as f32,
        );
        put(
            chunks,
            |c| &mut c.y_m,
            &st.cy[..n],
            |y| (y - origin[1]) as f32,
        );
        put(chunks, |c| &mut c.ux, &st.ux[..n], |u| u as f32);
        put(chunks, |c| &mut c.uy, &st.uy[..n], |u| u as f32);
        put(chunks, |c| &mut c.vx_mps, &st.vx[..n], |v| v as f32);
        put(chunks, |c| &mut c.vy_mps, &st.vy[..n], |v| v as f32);
        put(chunks, |c| &mut c.slack_m, &st.slack_m[..n], |s| s as f32);
    }
}

/// The state of a motion at every grid sample, from which a track is filled: centre (m),
/// velocity (m/s) and the |a_x|, |a_y| bounds over each sub-step `[t_j, t_j+1]` (m/s²; the
/// last sample's are not used), plus the buffers derived from them. Reusable: a caller that
/// refills a track per candidate keeps one per thread.
#[derive(Debug, Clone, Default)]
pub(crate) struct StateArrays {
    pub(crate) cx: Vec<f64>,
    pub(crate) cy: Vec<f64>,
    pub(crate) vx: Vec<f64>,
    pub(crate) vy: Vec<f64>,
    pub(crate) ax: Vec<f64>,
    pub(crate) ay: Vec<f64>,
    /// Grid times and steps `t_j+1 - t_j` (0 at the last sample), s; refreshed with the grid.
    pub(crate) times_s: Vec<f64>,
    step_s: Vec<f64>,
    grid: Option<TimeGrid>,
    /// |acceleration| bound over each sub-step (0 at the last sample), m/s².
    accel: Vec<f64>,
    /// Turn-rate bound over each sub-step (0 at the last sample), rad/s.
    turn: Vec<f64>,
    /// The unit velocity (the heading before the hold rule).
    ux: Vec<f64>,
    uy: Vec<f64>,
    /// The slack of [`SoaChunk::slack_m`], m.
    slack_m: Vec<f64>,
    /// Suffix maxima of `accel` and `turn`.
    ahead_a: Vec<f64>,
    ahead_w: Vec<f64>,
}

impl StateArrays {
    /// Makes the time arrays those of `grid` and sizes the state arrays for it.
    pub(crate) fn prepare(&mut self, grid: &TimeGrid) {
        if self.grid != Some(*grid) {
            let n = grid.len();
            self.times_s = grid.times_s();
            // The steps as the sampling computes them: t_j+1 - t_j, with t_n+1 = t_n.
            self.step_s = (0..n)
                .map(|j| grid.time_s(j + 1) - grid.time_s(j))
                .collect();
            self.grid = Some(*grid);
        }
        let n = grid.len();
        for v in [
            &mut self.cx,
            &mut self.cy,
            &mut self.vx,
            &mut self.vy,
            &mut self.ax,
            &mut self.ay,
        ] {
            v.resize(n, 0.0);
        }
    }

    /// Fills the state from `state(j, t_j)` (see [`Track::reset_with`]).
    fn collect(
        &mut self,
        grid: &TimeGrid,
        mut state: impl FnMut(usize, f64) -> ([f64; 2], [f64; 2], [f64; 2]),
    ) {
        self.prepare(grid);
        for j in 0..grid.len() {
            let (c, v, a) = state(j, self.times_s[j]);
            (self.cx[j], self.cy[j]) = (c[0], c[1]);
            (self.vx[j], self.vy[j]) = (v[0], v[1]);
            (self.ax[j], self.ay[j]) = (a[0], a[1]);
        }
    }

    /// Sizes the derived buffers for `grid`.
    fn prepare_derived(&mut self, grid: &TimeGrid) {
        self.prepare(grid);
        let n = grid.len();
        for v in [
            &mut self.accel,
            &mut self.turn,
            &mut self.ux,
            &mut self.uy,
            &mut self.ahead_a,
            &mut self.ahead_w,
            &mut self.slack_m,
        ] {
            v.resize(n, 0.0);
        }
    }
}

/// Fills a track's samples and single-precision arrays from `st` (sized by
/// [`StateArrays::prepare_derived`]); returns the largest acceleration and turn-rate bounds.
/// Array by array, so that the per-sample arithmetic vectorises (the ego's track is refilled
/// per candidate).
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+sse4.1"))]
fn fill_arrays(
    hold: f64,
    radius_m: f64,
    st: &mut StateArrays,
    samples: &mut Vec<Sample>,
    soa: &mut SoaPoses,
) -> (f64, f64) {
    let n = st.cx.len();
    let all_moving = derive_bounds(
        hold,
        &st.step_s,
        [&st.vx, &st.vy, &st.ax, &st.ay],
        [&mut st.accel, &mut st.turn, &mut st.ux, &mut st.uy],
    );
    // The last sample has no sub-step ahead of it.
    if let (Some(a), Some(w)) = (st.accel.last_mut(), st.turn.last_mut()) {
        (*a, *w) = (0.0, 0.0);
    }
    let StateArrays {
        cx,
        cy,
        vx,
        vy,
        accel,
        turn,
        ux,
        uy,
        ahead_a,
        ahead_w,
        ..
    } = &mut *st;
    // The heading: along the velocity, or held while the speed is below the hold speed.
    if !all_moving {
        let mut axis = [1.0, 0.0];
        for j in 0..n {
            let speed = (vx[j] * vx[j] + vy[j] * vy[j]).sqrt();
            if speed >= hold && speed > 0.0 {
                axis = [ux[j], uy[j]];
            }
            (ux[j], uy[j]) = (axis[0], axis[1]);
        }
    }
    // Suffix maxima: bounds valid from each sample to the horizon.
    let (cx, cy, vx, vy) = (&cx[..n], &cy[..n], &vx[..n], &vy[..n]);
    let (ux, uy, accel, turn) = (&ux[..n], &uy[..n], &accel[..n], &turn[..n]);
    let (ahead_a, ahead_w) = (&mut ahead_a[..n], &mut ahead_w[..n]);
    let (mut a, mut w) = (0.0f64, 0.0f64);
    // A plain comparison, not f64::max: the bounds are never NaN, and without max's NaN
    // handling the running maximum is one instruction per sample on its dependency chain.
    for j in (0..n).rev() {
        a = if accel[j] > a { accel[j] } else { a };
        w = if turn[j] > w { turn[j] } else { w };
        (ahead_a[j], ahead_w[j]) = (a, w);
    }
    samples.resize(n, Sample::default());
    for (j, s) in samples[..n].iter_mut().enumerate() {
        *s = Sample {
            centre_m: [cx[j], cy[j]],
            velocity_mps: [vx[j], vy[j]],
            axis: [ux[j], uy[j]],
            accel_bound_mps2: accel[j],
            turn_rate_bound_radps: turn[j],
            accel_bound_ahead_mps2: ahead_a[j],
            turn_rate_bound_ahead_radps: ahead_w[j],
        };
    }
    // The slack of every sub-step (0 at the last sample: no sub-step ahead, and its bounds
    // are 0).
    let two_r = 2.0 * radius_m;
    let (accel, turn, step_s) = (&st.accel[..n], &st.turn[..n], &st.step_s[..n]);
    for (j, slack) in st.slack_m[..n].iter_mut().enumerate() {
        let (a, w, h) = (accel[j], turn[j], step_s[j]);
        // An infinite turn-rate bound gives min(inf, 2r) = 2r.
        let turn = (radius_m * w * h).min(two_r);
        *slack = 0.5 * a * h * h + turn;
    }
    soa.fill(st);
    (a, w)
}

/// Per sample: the |acceleration| bound, the turn-rate bound and the unit velocity; returns
/// whether every sample moves at least at the hold speed. While the heading follows the
/// velocity it turns at |v x a| / |v|², bounded with the per-axis bounds over the sub-step;
/// it is constant while held; it may jump (infinite bound) when the speed may cross the hold
/// speed upwards. Branch-free per sample so that it vectorises.
#[inline(always)]
fn derive_bounds(
    hold: f64,
    step_s: &[f64],
    [vx, vy, ax, ay]: [&[f64]; 4],
    [accel, turn, ux, uy]: [&mut [f64]; 4],
) -> bool {
    let n = accel.len();
    let (step_s, vx, vy, ax, ay) = (&step_s[..n], &vx[..n], &vy[..n], &ax[..n], &ay[..n]);
    let (turn, ux, uy) = (&mut turn[..n], &mut ux[..n], &mut uy[..n]);
    let mut still = 0u32;
    for j in 0..n {
        let (vxj, vyj, axj, ayj, h) = (vx[j], vy[j], ax[j], ay[j], step_s[j]);
        let a = (axj * axj + ayj * ayj).sqrt();
        let speed = (vxj * vxj + vyj * vyj).sqrt();
        still |= u32::from(!(speed >= hold && speed > 0.0));
        ux[j] = vxj / speed;
        uy[j] = vyj / speed;
        let v_min = speed - a * h;
        let bx = vxj.abs() + axj * h;
        let by = vyj.abs() + ayj * h;
        let follow = (bx * ayj + by * axj) / (v_min * v_min);
        let follow = if v_min >= hold && v_min > 0.0 {
            follow
        } else {
            f64::INFINITY
        };
        turn[j] = if speed + a * h < hold { 0.0 } else { follow };
        accel[j] = a;
    }
    still == 0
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
mod tests {
    use super::*;
    use proptest::prelude::Just;

    /// The scalar sampling this crate used before the array-based fill, kept verbatim as the
    /// oracle: samples, single-precision arrays and the largest bounds of `motion` on `grid`.
    fn reference<M: Motion>(
        motion: &M,
        radius_m: f64,
        grid: &TimeGrid,
        hold: f64,
    ) -> (Vec<Sample>, SoaPoses, f64, f64) {
        let mut samples: Vec<Sample> = Vec::new();
        let mut axis = [1.0, 0.0];
        let (mut max_a, mut max_w) = (0.0f64, 0.0f64);
        let mut t_next = 0.0;
        for j in 0..grid.len() {
            let t = t_next;
            t_next = grid.time_s(j + 1);
            let (centre_m, velocity_mps) = motion.kinematics(t);
            let [ax, ay] = if j < grid.n_steps() {
                motion.accel_bounds_mps2(t, grid.time_s(j + 1))
            } else {
                [0.0, 0.0]
            };
            let accel = (ax * ax + ay * ay).sqrt();
            let speed =
                (velocity_mps[0] * velocity_mps[0] + velocity_mps[1] * velocity_mps[1]).sqrt();
            if speed >= hold && speed > 0.0 {
                axis = [velocity_mps[0] / speed, velocity_mps[1] / speed];
            }
            let (accel, turn) = if j < grid.n_steps() {
                let h = t_next - t;
                let v_min = speed - accel * h;
                let w = if speed + accel * h < hold {
                    0.0
                } else if v_min >= hold && v_min > 0.0 {
                    let vx = velocity_mps[0].abs() + ax * h;
                    let vy = velocity_mps[1].abs() + ay * h;
                    (vx * ay + vy * ax) / (v_min * v_min)
                } else {
                    f64::INFINITY
                };
                (accel, w)
            } else {
                (0.0, 0.0)
            };
            max_a = max_a.max(accel);
            max_w = max_w.max(turn);
            samples.push(Sample {
                centre_m,
                velocity_mps,
                axis,
                accel_bound_mps2: accel,
                turn_rate_bound_radps: turn,
                accel_bound_ahead_mps2: accel,
                turn_rate_bound_ahead_radps: turn,
            });
        }
        let (mut a, mut w) = (0.0f64, 0.0f64);
        for s in samples.iter_mut().rev() {
            a = a.max(s.accel_bound_mps2);
            w = w.max(s.turn_rate_bound_radps);
            s.accel_bound_ahead_mps2 = a;
            s.turn_rate_bound_ahead_radps = w;
        }
        let origin = samples.first().map_or([0.0, 0.0], |s| s.centre_m);
        let two_r = 2.0 * radius_m;
        let last = samples.len() - 1;
        let slack = |j: usize, s: &Sample| {
            if j < last {
                let h = grid.time_s(j + 1) - grid.time_s(j);
                let turn = (radius_m * s.turn_rate_bound_radps * h).min(two_r);
                (0.5 * s.accel_bound_mps2 * h * h + turn) as f32
            } else {
                0.0
            }
        };
        // Lanes past the last sample repeat it.
        let chunks = (0..samples.len().div_ceil(8))
            .map(|c| {
                let lane = |f: &dyn Fn(usize, &Sample) -> f32| {
                    std::array::from_fn(|l| {
                        let j = (8 * c + l).min(last);
                        f(j, &samples[j])
                    })
                };
                SoaChunk {
                    x_m: lane(&|_, s| (s.centre_m[0] - origin[0]) as f32),
                    y_m: lane(&|_, s| (s.centre_m[1] - origin[1]) as f32),
                    ux: lane(&|_, s| s.axis[0] as f32),
                    uy: lane(&|_, s| s.axis[1] as f32),
                    vx_mps: lane(&|_, s| s.velocity_mps[0] as f32),
                    vy_mps: lane(&|_, s| s.velocity_mps[1] as f32),
                    slack_m: lane(&slack),
                }
            })
            .collect();
        let soa = SoaPoses {
            origin_m: origin,
            chunks,
        };
        (samples, soa, max_a, max_w)
    }

    /// Bit for bit (NaN-free data): the array-based fill against the scalar reference.
    fn assert_same_as_reference<M: Motion + Clone>(track: &Track<M>, grid: &TimeGrid) {
        let (samples, soa, max_a, max_w) =
            reference(&track.motion, track.radius_m, grid, track.hold_speed_mps);
        assert_eq!(track.samples, samples);
        assert_eq!(track.soa, soa);
        assert_eq!(track.max_accel_mps2.to_bits(), max_a.to_bits());
        assert_eq!(track.max_turn_rate_radps.to_bits(), max_w.to_bits());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 200,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x7AC_F111),
            ..proptest::prelude::ProptestConfig::default()
        })]

        /// Candidates that cruise, brake to a stop (the heading then held), start from rest,
        /// change lanes; splines that stop and turn; on grids whose last step is shorter.
        #[test]
        fn array_fill_matches_the_scalar_reference(
            v0 in proptest::prop_oneof![Just(0.0), 0.0..0.6f64, 0.0..45.0f64],
            a in -8.0..4.0f64,
            y0 in 0.0..10.0f64, vy0 in -1.5..1.5f64, ay0 in -1.0..1.0f64, target in 0.0..10.0f64,
            step in proptest::prop_oneof![Just(0.1), 0.05..0.3f64],
            horizon in proptest::prop_oneof![Just(5.0), 1.0..6.0f64],
            hold in proptest::prop_oneof![Just(0.5), 0.0..2.0f64],
            pts in proptest::collection::vec((-1.0..3.0f64, -0.5..0.5f64), 6..30),
            reused in proptest::bool::ANY,
        ) {
            use crate::candidate::{EgoCandidate, Quintic};
            let g = TimeGrid::new(step, horizon);
            let lat = Quintic::new(y0, vy0, ay0, target, horizon);
            let motion = EgoCandidate::new(3.0, v0, a, lat);
            let ego = if reused {
                // A buffer that held another candidate first (as the map's threads reuse one).
                let other = EgoCandidate::new(0.0, 30.0, 1.0, lat);
                let mut t = Track::new(other, 5.21, 2.04, &g, hold);
                t.reset(motion, &g);
                t
            } else {
                Track::new(motion, 5.21, 2.04, &g, hold)
            };
            assert_same_as_reference(&ego, &g);
            // A spline through a path that stops (increments of 0) and turns.
            let mut p = [1.0, 2.0];
            let knots: Vec<[f64; 2]> = std::iter::once(p)
                .chain(pts.iter().map(|&(dx, dy)| {
                    p = [p[0] + dx.max(0.0), p[1] + dy];
                    p
                }))
                .collect();
            if let Some(s) = CubicSpline2::new(0.2, &knots, [v0.min(2.0), 0.0]) {
                let span = 0.2 * (knots.len() - 1) as f64;
                let g = TimeGrid::new(step, horizon.min(span));
                assert_same_as_reference(&Track::new(OtherMotion::Spline(s), 4.5, 1.9, &g, hold), &g);
            }
            let cv = OtherMotion::ConstantVelocity { position_m: [5.0, y0], velocity_mps: [v0, vy0 * 0.3] };
            assert_same_as_reference(&Track::new(cv, 4.0, 2.0, &g, hold), &g);
        }
    }

    #[test]
    fn grid_ends_at_the_horizon() {
        let g = TimeGrid::new(0.1, 5.0);
        assert_eq!(g.len(), 51);
        assert_eq!(g.time_s(50), 5.0);
        assert_eq!(g.step_index(5.0), 49);
        assert_eq!(g.last_index_at_or_before(0.35), 3);
        assert_eq!(g.last_index_at_or_before(g.time_s(3)), 3);
        assert_eq!(g.last_index_at_or_before(0.29), 2);
        let g = TimeGrid::new(0.3, 1.0);
        assert_eq!(g.times_s().len(), 5);
        assert_eq!(g.time_s(4), 1.0);
    }

    #[test]
    fn heading_is_held_below_the_hold_speed() {
        let g = TimeGrid::new(0.1, 2.0);
        // Moving diagonally and stopping at t = 1 s: the heading stays diagonal.
        let pts: Vec<[f64; 2]> = (0..=4)
            .map(|k| {
                let t = (0.5 * k as f64).min(1.0);
                [t - 0.5 * t * t, t - 0.5 * t * t]
            })
            .collect();
        let s = CubicSpline2::new(0.5, &pts, [1.0, 1.0]).unwrap();
        let track = Track::new(OtherMotion::Spline(s), 4.0, 2.0, &g, 0.5);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let last = track.samples.last().unwrap();
        assert!((last.axis[0].abs() - h).abs() < 1e-6 && (last.axis[1].abs() - h).abs() < 1e-6);
        // A standing vehicle points along the road.
        let still = OtherMotion::ConstantVelocity {
            position_m: [0.0, 0.0],
            velocity_mps: [0.0, 0.1],
        };
        let track = Track::new(still, 4.0, 2.0, &g, 0.5);
        assert!(track.samples.iter().all(|s| s.axis == [1.0, 0.0]));
        assert_eq!(track.max_turn_rate_radps, 0.0);
    }

    fn check_turn_bounds<M: Motion>(track: &Track<M>, grid: &TimeGrid) {
        for j in 0..grid.n_steps() {
            let (t0, t1) = (grid.time_s(j), grid.time_s(j + 1));
            let s = &track.samples[j];
            if !s.turn_rate_bound_radps.is_finite() {
                continue;
            }
            for k in 1..=20 {
                let t = t0 + (t1 - t0) * k as f64 / 20.0;
                let (b, _) = track.pose_at(grid, t);
                let dot = (b.axis[0] * s.axis[0] + b.axis[1] * s.axis[1]).clamp(-1.0, 1.0);
                let angle = dot.acos();
                assert!(
                    angle <= s.turn_rate_bound_radps * (t - t0) + 1e-7,
                    "sub-step {j}: turned {angle} rad, bound {}",
                    s.turn_rate_bound_radps * (t - t0)
                );
            }
        }
    }

    #[test]
    fn turn_rate_bounds_cover_dense_samples() {
        use crate::candidate::{EgoCandidate, Quintic};
        let g = TimeGrid::new(0.1, 5.0);
        for (v0, a) in [(30.0, 0.0), (12.0, -5.0), (3.0, -1.0), (20.0, 3.0)] {
            let lat = Quintic::new(2.0, 0.3, 0.2, 6.0, 5.0);
            let ego = Track::new(EgoCandidate::new(0.0, v0, a, lat), 5.21, 2.04, &g, 0.5);
            check_turn_bounds(&ego, &g);
        }
        let pts: Vec<[f64; 2]> = (0..=25)
            .map(|k| {
                let t = 0.2 * k as f64;
                [8.0 * t - 0.6 * t * t, 2.0 + 1.5 * (0.9 * t).sin()]
            })
            .collect();
        let s = CubicSpline2::new(0.2, &pts, [8.0, 1.35]).unwrap();
        check_turn_bounds(&Track::new(OtherMotion::Spline(s), 4.0, 2.0, &g, 0.5), &g);
        // Straight motion has no turn at all.
        let lat = Quintic::new(2.0, 0.0, 0.0, 2.0, 5.0);
        let ego = Track::new(EgoCandidate::new(0.0, 30.0, -5.0, lat), 5.21, 2.04, &g, 0.5);
        assert_eq!(ego.max_turn_rate_radps, 0.0);
    }
}
