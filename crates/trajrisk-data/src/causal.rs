//! Causal state estimates for the history of a window: every history state, the one at t0
//! included, is computed from positions at or before t0 only, as a vehicle must do online.
//!
//! Smoothing a whole track before cutting windows (the paper's protocol, kept as
//! `[data.smoothing] mode = "whole_track"`) lets the history see up to a filter length of the
//! future. In causal mode the reader keeps the raw positions and [`history_states`] estimates
//! the states of each window from `positions[t0 - history - lookback ..= t0]`; the future
//! ground truth is smoothed on its own ([`future_positions`], zero phase over
//! `positions[t0 ..= t0 + horizon]`), which never feeds an input.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use trajrisk_core::{RecordedTrack, VehicleState};

use crate::filter::{Butterworth1, derivative};
use crate::kalman::{self, AxisNoise, KalmanModel, NoiseHistory};

/// How the history states of a window are estimated from past positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CausalMethod {
    /// The zero-phase filter (forward and backward) over the window's past positions alone;
    /// derivatives by central differences inside, one-sided at t0.
    Window,
    /// One forward pass of the Butterworth filter (a causal filter: each state depends only
    /// on earlier positions, with the filter's lag); derivatives by backward differences.
    Forward,
    /// Per history step, a least-squares quadratic through the positions of the preceding
    /// `fit_s` seconds up to that step (each step uses only its own past).
    Poly,
    /// As `Poly` with a straight line: position and velocity from the line, acceleration from
    /// the change of that velocity over the history.
    Linear,
    /// A Kalman filter per axis run forward over the window's past positions (`kalman`), its
    /// noise levels estimated from the recording's positions at or before t0.
    Kalman,
}

/// The causal estimator of one recording, in native frames.
#[derive(Debug, Clone, PartialEq)]
pub struct CausalSmoothing {
    /// Estimator.
    pub method: CausalMethod,
    /// Low-pass for `Window` and `Forward`.
    pub filter: Butterworth1,
    /// Native frame interval, s.
    pub frame_dt_s: f64,
    /// Past frames before the history window the estimator may use.
    pub lookback_frames: i64,
    /// Frames of the quadratic fit of `Poly`.
    pub fit_frames: i64,
    /// Motion model of `Kalman`.
    pub kalman: KalmanModel,
    /// The recording's noise levels over time for `Kalman` (`None`: each window estimates them
    /// from its own positions).
    pub noise: Option<Arc<NoiseHistory>>,
}

/// How the states of a window's history come about.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum HistorySmoothing {
    /// The track's states as read (recorded, or smoothed over the whole track by the reader).
    #[default]
    AsRead,
    /// Estimated per window from raw positions at or before t0.
    Causal(CausalSmoothing),
}

/// States of `track` at frames `lo..=t0` (clipped to the track) from its raw positions at or
/// before `t0` only, where `lo = t0 - history_frames - lookback`. Returns the first frame of
/// the estimates and the estimates; `None` when the track has no state at or before `t0`
/// inside the window.
pub fn history_states(
    track: &RecordedTrack,
    t0: i64,
    history_frames: i64,
    c: &CausalSmoothing,
) -> Option<(i64, Vec<VehicleState>)> {
    let want_lo = t0 - history_frames;
    let lo = (want_lo - c.lookback_frames - c.fit_frames).max(track.first_frame);
    let hi = t0.min(track.last_frame());
    if hi < lo || hi < want_lo {
        return None;
    }
    let k0 = (lo - track.first_frame) as usize;
    let k1 = (hi - track.first_frame) as usize;
    let raw = &track.states[k0..=k1];
    let x: Vec<f64> = raw.iter().map(|s| s.x_m).collect();
    let y: Vec<f64> = raw.iter().map(|s| s.y_m).collect();
    let dt = c.frame_dt_s;
    let states = match c.method {
        CausalMethod::Window => {
            // Only the window (and the lookback) is filtered: drop the extra fit frames.
            let skip = (want_lo - c.lookback_frames - lo).max(0) as usize;
            let (mut xs, mut ys) = (x[skip..].to_vec(), y[skip..].to_vec());
            c.filter.filtfilt(&mut xs);
            c.filter.filtfilt(&mut ys);
            let s = with_derivatives(&xs, &ys, dt);
            return Some((lo + skip as i64, s));
        }
        CausalMethod::Kalman => {
            // As the window: the lookback and the history, not the fit frames.
            let skip = (want_lo - c.lookback_frames - lo).max(0) as usize;
            let (xs, ys) = (&x[skip..], &y[skip..]);
            let floor = AxisNoise::floor(c.kalman);
            let [nx, ny] = c
                .noise
                .as_ref()
                .and_then(|h| h.at(t0))
                .or_else(|| kalman::noise_of(c.kalman, xs, ys, dt))
                .unwrap_or([floor; 2]);
            let fx = kalman::filter(c.kalman, nx, dt, xs);
            let fy = kalman::filter(c.kalman, ny, dt, ys);
            let s = fx
                .iter()
                .zip(&fy)
                .map(|(a, b)| VehicleState {
                    x_m: a[0],
                    y_m: b[0],
                    vx_mps: a[1],
                    vy_mps: b[1],
                    ax_mps2: a[2],
                    ay_mps2: b[2],
                })
                .collect();
            return Some((lo + skip as i64, s));
        }
        CausalMethod::Forward => {
            let (mut xs, mut ys) = (x, y);
            c.filter.forward(&mut xs);
            c.filter.forward(&mut ys);
            let vx = backward_difference(&xs, dt);
            let vy = backward_difference(&ys, dt);
            let ax = backward_difference(&vx, dt);
            let ay = backward_difference(&vy, dt);
            (0..xs.len())
                .map(|i| VehicleState {
                    x_m: xs[i],
                    y_m: ys[i],
                    vx_mps: vx[i],
                    vy_mps: vy[i],
                    ax_mps2: ax[i],
                    ay_mps2: ay[i],
                })
                .collect()
        }
        CausalMethod::Linear => {
            let fits: Vec<([f64; 2], [f64; 2])> = (0..x.len())
                .map(|i| {
                    let a = i.saturating_sub(c.fit_frames.max(1) as usize);
                    (line_fit(&x[a..=i], dt), line_fit(&y[a..=i], dt))
                })
                .collect();
            let vx: Vec<f64> = fits.iter().map(|f| f.0[1]).collect();
            let vy: Vec<f64> = fits.iter().map(|f| f.1[1]).collect();
            let ax = backward_difference(&vx, dt);
            let ay = backward_difference(&vy, dt);
            fits.iter()
                .enumerate()
                .map(|(i, (fx, fy))| VehicleState {
                    x_m: fx[0],
                    y_m: fy[0],
                    vx_mps: fx[1],
                    vy_mps: fy[1],
                    ax_mps2: ax[i],
                    ay_mps2: ay[i],
                })
                .collect()
        }
        CausalMethod::Poly => (0..x.len())
            .map(|i| {
                let a = i.saturating_sub(c.fit_frames.max(2) as usize);
                let (px, py) = (quad_fit(&x[a..=i], dt), quad_fit(&y[a..=i], dt));
                VehicleState {
                    x_m: px[0],
                    y_m: py[0],
                    vx_mps: px[1],
                    vy_mps: py[1],
                    ax_mps2: px[2],
                    ay_mps2: py[2],
                }
            })
            .collect(),
    };
    Some((lo, states))
}

fn with_derivatives(x: &[f64], y: &[f64], dt: f64) -> Vec<VehicleState> {
    let vx = derivative(x, dt);
    let vy = derivative(y, dt);
    let ax = derivative(&vx, dt);
    let ay = derivative(&vy, dt);
    (0..x.len())
        .map(|i| VehicleState {
            x_m: x[i],
            y_m: y[i],
            vx_mps: vx[i],
            vy_mps: vy[i],
            ax_mps2: ax[i],
            ay_mps2: ay[i],
        })
        .collect()
}

/// Backward differences (causal); the first value copies the second.
fn backward_difference(x: &[f64], dt: f64) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    for i in 1..x.len() {
        out[i] = (x[i] - x[i - 1]) / dt;
    }
    if x.len() > 1 {
        out[0] = out[1];
    }
    out
}

/// Least-squares line through `v` (uniform step `dt`) evaluated at the last sample:
/// `[value, slope]`.
fn line_fit(v: &[f64], dt: f64) -> [f64; 2] {
    let n = v.len();
    let Some(&last) = v.last() else {
        return [0.0; 2];
    };
    if n == 1 {
        return [last, 0.0];
    }
    let ts: Vec<f64> = (0..n).map(|i| (i as f64 - (n - 1) as f64) * dt).collect();
    let tm = ts.iter().sum::<f64>() / n as f64;
    let vm = v.iter().sum::<f64>() / n as f64;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, val) in ts.iter().zip(v) {
        sxy += (t - tm) * (val - vm);
        sxx += (t - tm) * (t - tm);
    }
    let slope = sxy / sxx;
    [vm - slope * tm, slope]
}

/// Least-squares quadratic through `v` (uniform step `dt`), evaluated at the last sample:
/// `[value, first derivative, second derivative]`. Fewer than three samples: a line or a
/// constant.
fn quad_fit(v: &[f64], dt: f64) -> [f64; 3] {
    let n = v.len();
    let Some(&last) = v.last() else {
        return [0.0; 3];
    };
    if n == 1 {
        return [last, 0.0, 0.0];
    }
    // Time relative to the last sample, so the value and derivatives at t = 0 are the
    // coefficients.
    let ts: Vec<f64> = (0..n).map(|i| (i as f64 - (n - 1) as f64) * dt).collect();
    if n == 2 {
        let slope = (v[1] - v[0]) / dt;
        return [last, slope, 0.0];
    }
    // Normal equations of v = c0 + c1 t + c2 t^2 (Cramer's rule on the 3x3 system).
    let mut s = [0.0f64; 5];
    let mut b = [0.0f64; 3];
    for (t, &val) in ts.iter().zip(v) {
        let mut p = 1.0;
        for sk in &mut s {
            *sk += p;
            p *= t;
        }
        b[0] += val;
        b[1] += val * t;
        b[2] += val * t * t;
    }
    let m = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-300 {
        return [last, 0.0, 0.0];
    }
    let mut c = [0.0; 3];
    for (k, ck) in c.iter_mut().enumerate() {
        let mut mk = m;
        for r in 0..3 {
            mk[r][k] = b[r];
        }
        *ck = det(&mk) / d;
    }
    [c[0], c[1], 2.0 * c[2]]
}

/// The future ground truth of `track` after `t0`, positions at `t0 + k * step_frames` for
/// `k = 1..=steps`, smoothed zero phase over `positions[t0 ..= t0 + steps * step_frames]` on
/// its own; `None` when the track does not cover it.
pub fn future_positions(
    track: &RecordedTrack,
    t0: i64,
    step_frames: i64,
    steps: usize,
    filter: &Butterworth1,
) -> Option<Vec<[f64; 2]>> {
    let last = t0 + steps as i64 * step_frames;
    if t0 < track.first_frame || last > track.last_frame() {
        return None;
    }
    let k0 = (t0 - track.first_frame) as usize;
    let k1 = (last - track.first_frame) as usize;
    let mut x: Vec<f64> = track.states[k0..=k1].iter().map(|s| s.x_m).collect();
    let mut y: Vec<f64> = track.states[k0..=k1].iter().map(|s| s.y_m).collect();
    filter.filtfilt(&mut x);
    filter.filtfilt(&mut y);
    Some(
        (1..=steps)
            .map(|k| {
                let i = k * step_frames as usize;
                [x[i], y[i]]
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajrisk_core::VehicleSize;

    fn track(x: impl Fn(f64) -> f64, n: usize) -> RecordedTrack {
        RecordedTrack {
            track_id: 1,
            carriageway: 0,
            first_frame: 100,
            size: VehicleSize::default(),
            states: (0..n)
                .map(|i| VehicleState {
                    x_m: x(i as f64 * 0.1),
                    y_m: 1.0,
                    ..VehicleState::default()
                })
                .collect(),
            lane: vec![0; n],
        }
    }

    fn smoothing(method: CausalMethod) -> CausalSmoothing {
        CausalSmoothing {
            method,
            filter: Butterworth1::new(1.0, 10.0),
            frame_dt_s: 0.1,
            lookback_frames: 10,
            fit_frames: 10,
            kalman: KalmanModel::ConstantAcceleration,
            noise: None,
        }
    }

    #[test]
    fn quadratic_fit_is_exact_on_a_parabola() {
        // x = 3 + 2 t + 0.75 t^2 sampled at 0.1 s up to t = 1: at t = 1, x = 5.75, v = 3.5, a = 1.5.
        let v: Vec<f64> = (0..=10)
            .map(|i| {
                let t = i as f64 * 0.1;
                3.0 + 2.0 * t + 0.75 * t * t
            })
            .collect();
        let f = quad_fit(&v, 0.1);
        assert!(
            (f[0] - 5.75).abs() < 1e-9 && (f[1] - 3.5).abs() < 1e-9 && (f[2] - 1.5).abs() < 1e-9,
            "{f:?}"
        );
    }

    #[test]
    fn every_method_keeps_a_constant_speed_at_t0() {
        // 12 m/s: the state at t0 has 12 m/s and the true position. The forward filter lags
        // (checked for speed only); the window's zero-phase filter keeps a ramp up to the
        // start-up transient of its 6-sample padding at t0 (pole 0.51: 0.51^6 ~ 2 %).
        for method in [
            CausalMethod::Window,
            CausalMethod::Forward,
            CausalMethod::Poly,
            CausalMethod::Linear,
            CausalMethod::Kalman,
        ] {
            let t = track(|t| 12.0 * t, 80);
            let t0 = 150;
            let (first, s) = history_states(&t, t0, 30, &smoothing(method)).unwrap();
            let at_t0 = s[(t0 - first) as usize];
            let (tol_v, tol_x) = match method {
                CausalMethod::Window => (0.25, 0.05),
                _ => (1e-6, 1e-6),
            };
            assert!((at_t0.vx_mps - 12.0).abs() < tol_v, "{method:?}: {at_t0:?}");
            if method != CausalMethod::Forward {
                assert!(
                    (at_t0.x_m - 12.0 * 5.0).abs() < tol_x,
                    "{method:?}: {at_t0:?}"
                );
            }
        }
    }

    #[test]
    fn history_never_reads_positions_after_t0() {
        for method in [
            CausalMethod::Window,
            CausalMethod::Forward,
            CausalMethod::Poly,
            CausalMethod::Linear,
            CausalMethod::Kalman,
        ] {
            let a = track(|t| 10.0 * t + (3.0 * t).sin(), 100);
            let mut b = a.clone();
            let t0 = 150;
            for s in &mut b.states[(t0 - 100 + 1) as usize..] {
                s.x_m += 50.0;
                s.y_m -= 7.0;
            }
            for kalman in [
                KalmanModel::ConstantAcceleration,
                KalmanModel::ConstantVelocity,
                KalmanModel::Singer,
            ] {
                let c = CausalSmoothing {
                    kalman,
                    ..smoothing(method)
                };
                assert_eq!(
                    history_states(&a, t0, 30, &c),
                    history_states(&b, t0, 30, &c),
                    "{method:?} {kalman:?}"
                );
            }
        }
    }
}
