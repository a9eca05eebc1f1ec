//! The Gaussian output head (eq. 13): a linear layer from the decoder state to
//! `(mu_x, mu_y, s_x, s_y, r)` per step, then `sigma = exp(s)`, `rho = tanh(r)`, and the map
//! from the network's normalised output space to metres in the OV frame.
//!
//! The map is affine per step `k` and axis: `mu_m = base_m + scale_m[k] * mu`,
//! `sigma_m = scale_m[k] * exp(s)`, `rho` unchanged. `base_m` is zero (the network predicts
//! positions) or a constant-velocity extrapolation (it predicts the residual); `scale_m` comes
//! from the target normalisation. The head outputs sigma itself, never 1/sigma.
//!
//! With a floor `min_sigma_m > 0` the spread is `sigma_m = min_sigma_m + scale_m[k] * exp(s)`:
//! the NLL of a nearly deterministic target is then bounded below, so the network cannot buy
//! ever lower training loss by shrinking sigma towards the data's quantisation (see
//! [`crate::config::ModelConfig::min_sigma_m`]). A floor of 0 is the paper's head.
//!
//! Numerics: `s` is clamped to `[-LOG_SIGMA_CLAMP, LOG_SIGMA_CLAMP]` and `r` to
//! `[-RHO_PRE_CLAMP, RHO_PRE_CLAMP]` (so `|rho| <= 0.999`, `1 - rho^2 >= 0.002`); outside the
//! clamps the gradient is zero, as for `torch.clamp`.

use crate::activation::tanh;
use crate::linear::Linear;
use crate::params::ParamLayout;

/// Bound on the raw log-sigma in normalised units (`exp(±8)` spans 3e-4 to 3e3 scales).
pub const LOG_SIGMA_CLAMP: f32 = 8.0;
/// Bound on the raw correlation before `tanh` (`tanh(3.8) = 0.999`).
pub const RHO_PRE_CLAMP: f32 = 3.8;
/// Columns of the head's outputs in metres: `mu_x_m, mu_y_m, ln sigma_x_m, ln sigma_y_m, rho`.
pub const OUT_COLS: usize = 5;

/// The affine map from normalised outputs to metres, for one batch.
#[derive(Debug, Clone, Copy)]
pub struct OutputMap<'a> {
    /// Offset per sample and step, `[rows, steps, 2]` (sample-major), m; `None` = zero.
    pub base_m: Option<&'a [f32]>,
    /// Scale per step and axis, `[steps, 2]`, m per normalised unit.
    pub scale_m: &'a [f32],
    /// Added to every sigma, m (0: none).
    pub min_sigma_m: f32,
}

/// The output head.
#[derive(Debug, Clone)]
pub struct GaussianHead {
    /// The linear layer `decoder state -> 5`.
    pub fc: Linear,
}

impl GaussianHead {
    /// Registers `{name}.weight [5, H]` and `{name}.bias [5]`.
    pub fn new(layout: &mut ParamLayout, name: &str, state: usize) -> Self {
        Self {
            fc: Linear::new(layout, name, state, OUT_COLS),
        }
    }

    /// From decoder states, time-major `[steps * rows, H]`, to `raw [steps * rows, 5]` and
    /// `out [steps * rows, 5]` (metres, see [`OUT_COLS`]).
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        params: &[f32],
        h: &[f32],
        steps: usize,
        rows: usize,
        map: OutputMap<'_>,
        raw: &mut [f32],
        out: &mut [f32],
    ) {
        self.fc.forward(params, h, steps * rows, raw);
        for k in 0..steps {
            let (sx, sy) = (map.scale_m[2 * k], map.scale_m[2 * k + 1]);
            let (lsx, lsy) = (sx.ln(), sy.ln());
            for r in 0..rows {
                let row = (k * rows + r) * OUT_COLS;
                let v = &raw[row..row + OUT_COLS];
                let (bx, by) = match map.base_m {
                    Some(b) => (b[(r * steps + k) * 2], b[(r * steps + k) * 2 + 1]),
                    None => (0.0, 0.0),
                };
                let o = &mut out[row..row + OUT_COLS];
                o[0] = bx + sx * v[0];
                o[1] = by + sy * v[1];
                o[2] = log_sigma(lsx, v[2], map.min_sigma_m);
                o[3] = log_sigma(lsy, v[3], map.min_sigma_m);
                o[4] = tanh(v[4].clamp(-RHO_PRE_CLAMP, RHO_PRE_CLAMP));
            }
        }
    }

    /// Backward from `dout` (gradient w.r.t. `out`); `draw` is scratch `[steps * rows, 5]`.
    /// Accumulates the linear layer's gradients and writes `dh [steps * rows, H]`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        h: &[f32],
        steps: usize,
        rows: usize,
        map: OutputMap<'_>,
        raw: &[f32],
        out: &[f32],
        dout: &[f32],
        draw: &mut [f32],
        dh: &mut [f32],
    ) {
        let pass = |v: f32, bound: f32| if v.abs() < bound { 1.0 } else { 0.0 };
        for k in 0..steps {
            let (sx, sy) = (map.scale_m[2 * k], map.scale_m[2 * k + 1]);
            for r in 0..rows {
                let row = (k * rows + r) * OUT_COLS;
                let (v, o, d) = (&raw[row..row + 5], &out[row..row + 5], &dout[row..row + 5]);
                let g = &mut draw[row..row + 5];
                g[0] = sx * d[0];
                g[1] = sy * d[1];
                // d ln(m + e^(ln_scale + s)) / ds = 1 - m / sigma_m.
                let floor_share = |o: f32| {
                    if map.min_sigma_m > 0.0 {
                        1.0 - map.min_sigma_m * (-o).exp()
                    } else {
                        1.0
                    }
                };
                g[2] = d[2] * floor_share(o[2]) * pass(v[2], LOG_SIGMA_CLAMP);
                g[3] = d[3] * floor_share(o[3]) * pass(v[3], LOG_SIGMA_CLAMP);
                g[4] = d[4] * (1.0 - o[4] * o[4]) * pass(v[4], RHO_PRE_CLAMP);
            }
        }
        self.fc.backward(
            params,
            grads,
            h,
            &draw[..steps * rows * OUT_COLS],
            steps * rows,
            Some(dh),
        );
    }
}

/// `ln(min_sigma_m + exp(ln_scale + s))` with `s` clamped; exactly `ln_scale + s` without a
/// floor.
fn log_sigma(ln_scale: f32, s: f32, min_sigma_m: f32) -> f32 {
    let ls = ln_scale + s.clamp(-LOG_SIGMA_CLAMP, LOG_SIGMA_CLAMP);
    if min_sigma_m > 0.0 {
        (min_sigma_m + ls.exp()).ln()
    } else {
        ls
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{Tolerance, check, random_vec, rng, weighted_sum};

    #[test]
    fn head_gradients_match_finite_differences() {
        gradients_match(0.0);
    }

    #[test]
    fn head_gradients_with_a_sigma_floor_match_finite_differences() {
        gradients_match(0.3);
    }

    fn gradients_match(min_sigma_m: f32) {
        let mut r = rng(9);
        let (steps, rows, h) = (3, 2, 4);
        let mut layout = ParamLayout::default();
        let head = GaussianHead::new(&mut layout, "op", h);
        let mut params = layout.init(&mut r);
        let mut x = random_vec(&mut r, steps * rows * h, 1.0);
        let base = random_vec(&mut r, rows * steps * 2, 3.0);
        let scale = [0.5, 0.2, 1.0, 0.3, 2.0, 0.7];
        let map = OutputMap {
            base_m: Some(&base),
            scale_m: &scale,
            min_sigma_m,
        };
        let w = random_vec(&mut r, steps * rows * 5, 1.0);
        let n = steps * rows * 5;
        let run = |p: &[f32], x: &[f32]| {
            let (mut raw, mut out) = (vec![0.0; n], vec![0.0; n]);
            head.forward(p, x, steps, rows, map, &mut raw, &mut out);
            (raw, out)
        };
        let (raw, out) = run(&params, &x);
        // sigma_m = floor + scale * exp(s): check one entry against the definition.
        assert!((out[2].exp() - (min_sigma_m + scale[0] * raw[2].exp())).abs() < 1e-5);
        let mut grads = vec![0.0; layout.len()];
        let (mut draw, mut dh) = (vec![0.0; n], vec![0.0; steps * rows * h]);
        head.backward(
            &params, &mut grads, &x, steps, rows, map, &raw, &out, &w, &mut draw, &mut dh,
        );
        let x0 = x.clone();
        check(
            "head params",
            &mut params,
            &grads,
            |p| weighted_sum(&run(p, &x0).1, &w),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
        let p0 = params.clone();
        check(
            "head h",
            &mut x,
            &dh,
            |x| weighted_sum(&run(&p0, x).1, &w),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
    }
}
