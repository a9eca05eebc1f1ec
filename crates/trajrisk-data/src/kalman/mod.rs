//! A Kalman filter per road axis for the causal history estimate, with its measurement and
//! process noise estimated from the recording.
//!
//! Model (per axis, sampled every `dt`): positions `z_k = p_k + v_k` with white measurement
//! noise `v_k` of variance `R`, and `p` the output of a continuous white-noise model, either
//! constant acceleration (white jerk of power spectral density `q`, m²/s⁵) or constant
//! velocity (white acceleration, `q` in m²/s³). Then the `m`-th difference of the positions
//! (`m` = 3 for constant acceleration, 2 for constant velocity) is a moving average of known
//! structure: taken at a stride of `h` seconds, its autocovariance at lag `j` strides is
//! `q a_j h^(2m-1) + R b_j`, with `a_j` the autocorrelation of the B-spline kernel that the
//! differencing makes of the integrated noise, and `b_j` that of the difference coefficients.
//! `AxisNoise::fit` solves for `q` and `R` by least squares over the lags `0..=m` of strides
//! from 0.1 to 1.6 s: at one frame the measurement noise dominates and at a second the motion
//! does, so together they pin both.
//!
//! The noise levels are a property of the sensor and of the traffic, so they are estimated
//! per recording, pooled over every track ([`NoiseHistory`]); to keep each window causal, the
//! levels a window at `t0` uses come only from positions at or before `t0` (products of
//! differences whose last position is at or before `t0`), as a roadside tracker that has run
//! since the start of the recording would have them. A window's own 3 s alone (about 30
//! differences) would give levels too noisy to trust.

use serde::{Deserialize, Serialize};
use trajrisk_core::Recording;

/// The motion model of the filter, per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KalmanModel {
    /// State: position, velocity, acceleration; continuous white jerk.
    ConstantAcceleration,
    /// State: position, velocity; continuous white acceleration (the acceleration reported is
    /// zero).
    ConstantVelocity,
    /// State: position, velocity, acceleration; the acceleration decays towards zero with a
    /// time constant `tau` and is driven by white noise (Singer's manoeuvre model: an
    /// acceleration lasts about `tau`). It holds the other two as limits (`tau` -> 0: white
    /// acceleration; `tau` -> infinity: white jerk), and `tau` is estimated with the noise.
    Singer,
}

/// The strides of the differences, s (rounded to whole frames): at one frame the measurement
/// noise dominates the differences and the process noise is invisible under it (for white
/// jerk at 10 Hz its share of the third difference's variance is about 1e-5); over a second
/// the process dominates. Fitting both terms across strides from 0.1 to 1.6 s makes both
/// identifiable, over the time scales a 1-5 s prediction depends on.
const STRIDES_S: [f64; 5] = [0.1, 0.2, 0.4, 0.8, 1.6];
/// Lags per stride: `0..=order`, every lag at which the measurement term is non-zero.
const MAX_LAGS: usize = 4;
/// Autocovariance terms per axis: strides x lags.
const TERMS: usize = STRIDES_S.len() * MAX_LAGS;

/// The smallest measurement variance the fit returns, m² (0.1 mm standard deviation): a
/// noise-free input gives a filter that follows its positions instead of a singular one.
pub const MIN_MEASUREMENT_VAR_M2: f64 = 1e-8;
/// The smallest process-noise density the fit returns (m²/s⁵ or m²/s³).
pub const MIN_PROCESS_PSD: f64 = 1e-8;

impl KalmanModel {
    /// The order of the difference that makes the motion stationary (3 for constant
    /// acceleration, 2 otherwise).
    pub fn order(self) -> usize {
        match self {
            KalmanModel::ConstantAcceleration => 3,
            KalmanModel::ConstantVelocity | KalmanModel::Singer => 2,
        }
    }

    /// Lags per stride in the fit: every lag at which the measurement term is non-zero, and
    /// for `Singer` one more, where only the correlated acceleration lives (it fixes `tau`).
    fn lags(self) -> usize {
        match self {
            KalmanModel::Singer => 4,
            _ => self.order() + 1,
        }
    }

    /// Autocovariance at lag `j` (in strides) of the `order`-th difference at stride `h_s`
    /// (seconds) of the sampled positions, per unit process density (`a_j`) and per unit
    /// measurement variance (`b_j`); `tau_s` is `Singer`'s acceleration time constant.
    fn moments(self, lag: usize, h_s: f64, tau_s: f64) -> (f64, f64) {
        match self {
            // Three boxes of width h convolved: the quadratic B-spline; its autocorrelation
            // at the integers is the quintic B-spline there: 66, 26, 1 (/120) h^5.
            KalmanModel::ConstantAcceleration => {
                let a = [11.0 / 20.0, 13.0 / 60.0, 1.0 / 120.0, 0.0];
                let b = [20.0, -15.0, 6.0, -1.0];
                (a[lag] * h_s.powi(5), b[lag])
            }
            // Two boxes: the hat; autocorrelation the cubic B-spline: 4, 1 (/6) h^3.
            KalmanModel::ConstantVelocity => {
                let a = [2.0 / 3.0, 1.0 / 6.0, 0.0, 0.0];
                let b = [6.0, -4.0, 1.0, 0.0];
                (a[lag] * h_s.powi(3), b[lag])
            }
            // Second differences c = (1, -2, 1) of a position whose acceleration has the
            // covariance sigma^2 exp(-|u|/tau): Cov = sum_ik c_i c_k G((k + j - i) h), with G
            // the even function whose fourth derivative is that covariance, G(u) = tau^4
            // exp(-|u|/tau) + tau |u|^3 / 6 + tau^3 |u| (even polynomials of degree < 4
            // cancel in the sum). Per unit sigma^2.
            KalmanModel::Singer => {
                let c = [1.0, -2.0, 1.0];
                let g = |u: f64| {
                    let u = u.abs();
                    tau_s.powi(4) * (-u / tau_s).exp() + tau_s * u.powi(3) / 6.0 + tau_s.powi(3) * u
                };
                let mut a = 0.0;
                for (i, ci) in c.iter().enumerate() {
                    for (k, ck) in c.iter().enumerate() {
                        a += ci * ck * g((k as f64 + lag as f64 - i as f64) * h_s);
                    }
                }
                let b = [6.0, -4.0, 1.0, 0.0];
                (a, b[lag])
            }
        }
    }

    /// Transition and process covariance per unit density (`Singer`: per unit variance of
    /// the acceleration) over one step of `step_s`.
    fn transition(self, step_s: f64, tau_s: f64) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
        let t = step_s;
        match self {
            KalmanModel::ConstantAcceleration => (
                [[1.0, t, t * t / 2.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]],
                [
                    [t.powi(5) / 20.0, t.powi(4) / 8.0, t.powi(3) / 6.0],
                    [t.powi(4) / 8.0, t.powi(3) / 3.0, t * t / 2.0],
                    [t.powi(3) / 6.0, t * t / 2.0, t],
                ],
            ),
            KalmanModel::ConstantVelocity => (
                [[1.0, t, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]],
                [
                    [t.powi(3) / 3.0, t * t / 2.0, 0.0],
                    [t * t / 2.0, t, 0.0],
                    [0.0, 0.0, 0.0],
                ],
            ),
            KalmanModel::Singer => {
                // da = -a / tau dt + dW with intensity 2 sigma^2 / tau (stationary variance
                // sigma^2). The response to a unit acceleration impulse s ago:
                let alpha = 1.0 / tau_s;
                let phi = |s: f64| {
                    let e = (-alpha * s).exp_m1();
                    [(alpha * s + e) / (alpha * alpha), -e / alpha, e + 1.0]
                };
                let f = phi(t);
                // Q = (2 sigma^2 / tau) int_0^t phi(s) phi(s)' ds, by Simpson's rule (the
                // integrand is smooth; 64 intervals are exact to ~1e-12 relative).
                let n = 64;
                let mut q = [[0.0; 3]; 3];
                for k in 0..=n {
                    let w = if k == 0 || k == n {
                        1.0
                    } else if k % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    let p = phi(t * k as f64 / n as f64);
                    for i in 0..3 {
                        for j in 0..3 {
                            q[i][j] += w * p[i] * p[j];
                        }
                    }
                }
                let scale = 2.0 * alpha * t / (3.0 * n as f64);
                (
                    [[1.0, t, f[0]], [0.0, 1.0, f[1]], [0.0, 0.0, f[2]]],
                    q.map(|row| row.map(|v| v * scale)),
                )
            }
        }
    }
}

/// Noise levels of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisNoise {
    /// Power spectral density of the white jerk (m²/s⁵) or acceleration (m²/s³); for
    /// `Singer` the variance of the acceleration (m²/s⁴).
    pub process_psd: f64,
    /// Variance of the position measurement noise, m².
    pub measurement_var_m2: f64,
    /// `Singer`: the time constant of the acceleration's decay, s (unused by the others).
    pub accel_time_constant_s: f64,
}

/// The range of `Singer`'s acceleration time constants the fit searches, s.
pub const TAU_RANGE_S: (f64, f64) = (0.1, 30.0);

/// The strides in frames at `frame_dt_s`, at least one frame, without repeats.
fn strides(frame_dt_s: f64) -> Vec<usize> {
    let mut s: Vec<usize> = STRIDES_S
        .iter()
        .map(|h| ((h / frame_dt_s).round() as usize).max(1))
        .collect();
    s.dedup();
    s
}

impl AxisNoise {
    /// The floors: a noise-free, motion-free axis.
    pub fn floor(model: KalmanModel) -> Self {
        Self {
            process_psd: MIN_PROCESS_PSD,
            measurement_var_m2: MIN_MEASUREMENT_VAR_M2,
            accel_time_constant_s: match model {
                KalmanModel::Singer => 1.0,
                _ => 0.0,
            },
        }
    }

    /// Least-squares noise levels (each at least its floor) from the autocovariances of the
    /// `order`-th differences: `gamma[i * MAX_LAGS + j]` at stride `strides[i]` frames and lag
    /// `j` strides (`None` where nothing was measured). Each stride's equations are scaled by
    /// its lag-0 value, so that every stride counts by its relative error rather than the
    /// longest (largest) dominating. `Singer`'s time constant: the best fit over a grid in
    /// log tau, refined by golden section.
    fn fit(
        model: KalmanModel,
        gamma: &[Option<f64>],
        strides: &[usize],
        frame_dt_s: f64,
    ) -> Option<Self> {
        if model != KalmanModel::Singer {
            return Self::fit_at(model, gamma, strides, frame_dt_s, 0.0).map(|(n, _)| n);
        }
        let (lo, hi) = (TAU_RANGE_S.0.ln(), TAU_RANGE_S.1.ln());
        let cost = |log_tau: f64| {
            Self::fit_at(model, gamma, strides, frame_dt_s, log_tau.exp())
                .map_or(f64::INFINITY, |(_, c)| c)
        };
        let grid = 16;
        let points: Vec<f64> = (0..=grid)
            .map(|k| lo + (hi - lo) * k as f64 / grid as f64)
            .collect();
        let costs: Vec<f64> = points.iter().map(|&p| cost(p)).collect();
        let best = (0..=grid).min_by(|&i, &j| costs[i].total_cmp(&costs[j]))?;
        let (mut a, mut b) = (points[best.saturating_sub(1)], points[(best + 1).min(grid)]);
        let golden = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..30 {
            let (c, d) = (b - golden * (b - a), a + golden * (b - a));
            if cost(c) < cost(d) {
                b = d;
            } else {
                a = c;
            }
        }
        Self::fit_at(model, gamma, strides, frame_dt_s, ((a + b) / 2.0).exp()).map(|(n, _)| n)
    }

    /// The linear least-squares fit at a given `tau_s`, and its weighted squared residual.
    fn fit_at(
        model: KalmanModel,
        gamma: &[Option<f64>],
        strides: &[usize],
        frame_dt_s: f64,
        tau_s: f64,
    ) -> Option<(Self, f64)> {
        let lags = model.lags();
        let mut rows: Vec<(f64, f64, f64)> = Vec::new();
        let mut measured = false;
        for (i, &s) in strides.iter().enumerate() {
            let Some(g0) = gamma.get(i * MAX_LAGS).copied().flatten() else {
                continue;
            };
            measured = true;
            if g0.is_nan() || g0 <= 0.0 {
                continue;
            }
            let h = s as f64 * frame_dt_s;
            for j in 0..lags {
                let Some(g) = gamma.get(i * MAX_LAGS + j).copied().flatten() else {
                    continue;
                };
                let (a, b) = model.moments(j, h, tau_s);
                rows.push((a / g0, b / g0, g / g0));
            }
        }
        let mut out = Self::floor(model);
        out.accel_time_constant_s = tau_s;
        if rows.is_empty() {
            // Differences measured and all zero: a noise-free, motion-free stretch.
            return measured.then_some((out, 0.0));
        }
        // Normal equations of g = q a + R b.
        let (mut aa, mut ab, mut bb, mut ag, mut bg) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(a, b, g) in &rows {
            aa += a * a;
            ab += a * b;
            bb += b * b;
            ag += a * g;
            bg += b * g;
        }
        let det = aa * bb - ab * ab;
        let (mut q, mut r) = if det.abs() > 1e-12 * aa * bb {
            ((ag * bb - bg * ab) / det, (bg * aa - ag * ab) / det)
        } else {
            (0.0, if bb > 0.0 { bg / bb } else { 0.0 })
        };
        // A negative component: the best fit with it at zero (the other alone).
        if q < 0.0 {
            q = 0.0;
            r = if bb > 0.0 { (bg / bb).max(0.0) } else { 0.0 };
        } else if r < 0.0 {
            r = 0.0;
            q = if aa > 0.0 { (ag / aa).max(0.0) } else { 0.0 };
        }
        let cost = rows
            .iter()
            .map(|&(a, b, g)| (g - q * a - r * b).powi(2))
            .sum::<f64>();
        let floor = |v: f64, min: f64| if v.is_finite() { v.max(min) } else { min };
        out.process_psd = floor(q, MIN_PROCESS_PSD);
        out.measurement_var_m2 = floor(r, MIN_MEASUREMENT_VAR_M2);
        Some((out, cost))
    }
}

/// Sums of products of differences and their counts, per (stride, lag) term, of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TermSums {
    sum: [f64; TERMS],
    count: [f64; TERMS],
}

impl Default for TermSums {
    fn default() -> Self {
        Self {
            sum: [0.0; TERMS],
            count: [0.0; TERMS],
        }
    }
}

impl TermSums {
    fn add(&mut self, other: &TermSums) {
        for t in 0..TERMS {
            self.sum[t] += other.sum[t];
            self.count[t] += other.count[t];
        }
    }

    fn autocovariances(&self) -> Vec<Option<f64>> {
        (0..TERMS)
            .map(|t| (self.count[t] > 0.0).then(|| self.sum[t] / self.count[t]))
            .collect()
    }
}

/// `d[k] = order-th difference at stride s of z, over z[k], z[k + s], ..., z[k + order s]`.
fn differences(z: &[f64], order: usize, s: usize) -> Vec<f64> {
    let mut d = z.to_vec();
    for _ in 0..order {
        if d.len() <= s {
            return Vec::new();
        }
        d = (0..d.len() - s).map(|k| d[k + s] - d[k]).collect();
    }
    d
}

/// Calls `add(term, last, product)` for every product of differences of `z`: `last` is the
/// index in `z` of the last position the product depends on.
fn for_each_product(
    model: KalmanModel,
    z: &[f64],
    strides: &[usize],
    mut add: impl FnMut(usize, usize, f64),
) {
    let order = model.order();
    for (i, &s) in strides.iter().enumerate() {
        let d = differences(z, order, s);
        for k in 0..d.len() {
            for j in 0..model.lags() {
                let Some(&dk2) = d.get(k + j * s) else {
                    break;
                };
                let p = d[k] * dk2;
                if p.is_finite() {
                    add(i * MAX_LAGS + j, k + j * s + order * s, p);
                }
            }
        }
    }
}

/// The noise levels of both axes from the positions `x`, `y` of one stretch alone, sampled
/// every `frame_dt_s` (the fallback when no recording-wide history is at hand); `None` when
/// it is too short for any difference.
pub fn noise_of(
    model: KalmanModel,
    x: &[f64],
    y: &[f64],
    frame_dt_s: f64,
) -> Option<[AxisNoise; 2]> {
    let strides = strides(frame_dt_s);
    let fit = |z: &[f64]| {
        let mut s = TermSums::default();
        for_each_product(model, z, &strides, |t, _, p| {
            s.sum[t] += p;
            s.count[t] += 1.0;
        });
        AxisNoise::fit(model, &s.autocovariances(), &strides, frame_dt_s)
    };
    Some([fit(x)?, fit(y)?])
}

/// A stretch of consecutive frames that some track covers, and where its frames start in the
/// per-frame arrays.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Span {
    first: i64,
    last: i64,
    offset: usize,
}

/// The recording-wide noise levels as they stood at every frame: cumulative sums, over every
/// track, of the products of differences whose last position is at or before that frame.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseHistory {
    model: KalmanModel,
    frame_dt_s: f64,
    strides: Vec<usize>,
    /// The frames some track covers, merged, in order.
    spans: Vec<Span>,
    /// Per covered frame (in span order), cumulative sums of both axes.
    cumulative: Vec<[TermSums; 2]>,
}

impl NoiseHistory {
    /// Accumulates every track of `recording` (positions as read, raw in causal mode).
    pub fn from_recording(recording: &Recording, model: KalmanModel) -> Self {
        let frame_dt_s = 1.0 / recording.frame_rate_hz;
        let strides = strides(frame_dt_s);
        let mut ranges: Vec<(i64, i64)> = recording
            .tracks
            .iter()
            .filter(|t| !t.states.is_empty())
            .map(|t| (t.first_frame, t.last_frame()))
            .collect();
        ranges.sort_unstable();
        let mut spans: Vec<Span> = Vec::new();
        let mut covered = 0usize;
        for (first, last) in ranges {
            match spans.last_mut() {
                Some(s) if first <= s.last.saturating_add(1) => {
                    if last > s.last {
                        covered += (last - s.last) as usize;
                        s.last = last;
                    }
                }
                _ => {
                    spans.push(Span {
                        first,
                        last,
                        offset: covered,
                    });
                    covered += (last - first + 1) as usize;
                }
            }
        }
        let mut cumulative = vec![[TermSums::default(); 2]; covered];
        for t in &recording.tracks {
            let Some(base) = index_in(&spans, t.first_frame) else {
                continue;
            };
            let x: Vec<f64> = t.states.iter().map(|s| s.x_m).collect();
            let y: Vec<f64> = t.states.iter().map(|s| s.y_m).collect();
            for (axis, z) in [x, y].iter().enumerate() {
                for_each_product(model, z, &strides, |term, last, p| {
                    if let Some(at) = cumulative.get_mut(base + last) {
                        at[axis].sum[term] += p;
                        at[axis].count[term] += 1.0;
                    }
                });
            }
        }
        for i in 1..cumulative.len() {
            let prev = cumulative[i - 1];
            for (axis, p) in prev.iter().enumerate() {
                cumulative[i][axis].add(p);
            }
        }
        Self {
            model,
            frame_dt_s,
            strides,
            spans,
            cumulative,
        }
    }

    /// The noise levels of both axes from every product known at or before `frame`; `None`
    /// before there is any.
    pub fn at(&self, frame: i64) -> Option<[AxisNoise; 2]> {
        // The last covered frame at or before `frame`.
        let i = self.spans.partition_point(|s| s.first <= frame);
        let span = self.spans.get(i.checked_sub(1)?)?;
        let idx = span.offset + (frame.min(span.last) - span.first) as usize;
        let sums = self.cumulative.get(idx)?;
        let fit = |axis: usize| {
            AxisNoise::fit(
                self.model,
                &sums[axis].autocovariances(),
                &self.strides,
                self.frame_dt_s,
            )
        };
        Some([fit(0)?, fit(1)?])
    }

    /// The motion model the sums were made for.
    pub fn model(&self) -> KalmanModel {
        self.model
    }
}

/// Index of `frame` in the per-frame arrays of `spans`.
fn index_in(spans: &[Span], frame: i64) -> Option<usize> {
    let i = spans.partition_point(|s| s.first <= frame);
    let s = spans.get(i.checked_sub(1)?)?;
    (frame <= s.last).then(|| s.offset + (frame - s.first) as usize)
}

/// Prior standard deviations of velocity (m/s) and acceleration (m/s²) at the first position:
/// far wider than any vehicle's, so the estimates come from the data within a few samples.
const PRIOR_SPEED_SD_MPS: f64 = 100.0;
const PRIOR_ACCEL_SD_MPS2: f64 = 30.0;

/// One filtered state of an axis: position, velocity, acceleration.
pub type AxisState = [f64; 3];

/// Runs the filter forward over positions `z` sampled every `step_s`: each output is the
/// estimate from `z[..=k]` alone. The first state is the first position with a wide prior on
/// velocity and acceleration.
pub fn filter(model: KalmanModel, noise: AxisNoise, step_s: f64, z: &[f64]) -> Vec<AxisState> {
    let (f, q_unit) = model.transition(step_s, noise.accel_time_constant_s);
    let q = q_unit.map(|row| row.map(|v| v * noise.process_psd));
    let r = noise.measurement_var_m2;
    let Some(&z0) = z.first() else {
        return Vec::new();
    };
    let mut x = [z0, 0.0, 0.0];
    let mut p = [[0.0; 3]; 3];
    p[0][0] = r;
    p[1][1] = PRIOR_SPEED_SD_MPS * PRIOR_SPEED_SD_MPS;
    if model != KalmanModel::ConstantVelocity {
        p[2][2] = PRIOR_ACCEL_SD_MPS2 * PRIOR_ACCEL_SD_MPS2;
    }
    let mut out = Vec::with_capacity(z.len());
    out.push(x);
    for &zk in &z[1..] {
        (x, p) = predict(&f, &q, x, &p);
        (x, p) = update(x, &p, zk, r);
        out.push(x);
    }
    out
}

fn predict(
    f: &[[f64; 3]; 3],
    q: &[[f64; 3]; 3],
    x: AxisState,
    p: &[[f64; 3]; 3],
) -> (AxisState, [[f64; 3]; 3]) {
    let mut xn = [0.0; 3];
    for i in 0..3 {
        xn[i] = (0..3).map(|k| f[i][k] * x[k]).sum();
    }
    let mut fp = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            fp[i][j] = (0..3).map(|k| f[i][k] * p[k][j]).sum();
        }
    }
    let mut pn = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            pn[i][j] = (0..3).map(|k| fp[i][k] * f[j][k]).sum::<f64>() + q[i][j];
        }
    }
    (xn, pn)
}

/// The measurement update in Joseph form (stays symmetric and positive semi-definite).
fn update(x: AxisState, p: &[[f64; 3]; 3], z: f64, r: f64) -> (AxisState, [[f64; 3]; 3]) {
    let s = p[0][0] + r;
    if !(s > 0.0 && s.is_finite()) {
        return (x, *p);
    }
    let k = [p[0][0] / s, p[1][0] / s, p[2][0] / s];
    let innovation = z - x[0];
    let xn = [
        x[0] + k[0] * innovation,
        x[1] + k[1] * innovation,
        x[2] + k[2] * innovation,
    ];
    // (I - K H) P (I - K H)' + K R K', H = [1 0 0].
    let mut a = [[0.0; 3]; 3];
    for (i, row) in a.iter_mut().enumerate() {
        row[i] = 1.0;
        row[0] -= k[i];
    }
    let mut ap = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            ap[i][j] = (0..3).map(|m| a[i][m] * p[m][j]).sum();
        }
    }
    let mut pn = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            pn[i][j] = (0..3).map(|m| ap[i][m] * a[j][m]).sum::<f64>() + k[i] * k[j] * r;
        }
    }
    (xn, pn)
}

/// The filter's steady-state covariance after an update (the fixed point of the Riccati
/// recursion), by iterating it from the prior for `steps` steps.
pub fn steady_state_covariance(
    model: KalmanModel,
    noise: AxisNoise,
    step_s: f64,
    steps: usize,
) -> [[f64; 3]; 3] {
    let (f, q_unit) = model.transition(step_s, noise.accel_time_constant_s);
    let q = q_unit.map(|row| row.map(|v| v * noise.process_psd));
    let mut p = [[0.0; 3]; 3];
    p[0][0] = noise.measurement_var_m2;
    p[1][1] = PRIOR_SPEED_SD_MPS * PRIOR_SPEED_SD_MPS;
    if model != KalmanModel::ConstantVelocity {
        p[2][2] = PRIOR_ACCEL_SD_MPS2 * PRIOR_ACCEL_SD_MPS2;
    }
    let mut x = [0.0; 3];
    for _ in 0..steps {
        (x, p) = predict(&f, &q, x, &p);
        (x, p) = update(x, &p, 0.0, noise.measurement_var_m2);
    }
    let _ = x;
    p
}

#[cfg(test)]
mod tests;
