//! A track's samples as arrays: the state of a motion at every grid sample, the bounds and
//! headings derived from it in vectorised loops, and the single-precision poses in chunks of
//! eight samples that the risk kernel reads.

use super::{Sample, TimeGrid};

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
    pub(super) fn collect(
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
    pub(super) fn prepare_derived(&mut self, grid: &TimeGrid) {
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
pub(super) fn fill_arrays(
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
