//! Training losses on the head's outputs in metres (rows time-major, `[steps * rows, 5]`, see
//! [`crate::head::OUT_COLS`]); ground truth sample-major `[rows, steps, 2]` as in the cache.
//!
//! Both return the loss averaged over the batch rows they are given, scaled by `1 / norm_rows`
//! so that shards of one batch can be summed (pass the full batch size).

use crate::head::OUT_COLS;

/// Added under the square root of the per-sample RMSE, m²: keeps its gradient finite when a
/// prediction is exact (the gradient of `sqrt` at 0 is infinite).
pub const RMSE_EPS_M2: f64 = 1e-4;

/// Eq. (3) per sample, averaged over samples:
/// `sum_r sqrt(mean_k |mu_rk - y_rk|^2 + eps) / norm_rows`. Writes the gradient w.r.t. the
/// means into `dout` (other columns zero).
pub fn rmse(
    out: &[f32],
    truth: &[f32],
    steps: usize,
    rows: usize,
    norm_rows: usize,
    dout: &mut [f32],
) -> f64 {
    let mut total = 0.0;
    for r in 0..rows {
        let mut sq = 0.0f64;
        for k in 0..steps {
            let o = &out[(k * rows + r) * OUT_COLS..];
            let (dx, dy) = (
                o[0] - truth[(r * steps + k) * 2],
                o[1] - truth[(r * steps + k) * 2 + 1],
            );
            sq += (dx as f64).powi(2) + (dy as f64).powi(2);
        }
        let value = (sq / steps as f64 + RMSE_EPS_M2).sqrt();
        total += value;
        // d value / d dx = dx / (steps * value)
        let coef = 1.0 / (steps as f64 * value * norm_rows as f64);
        for k in 0..steps {
            let row = (k * rows + r) * OUT_COLS;
            let o = &out[row..];
            let (dx, dy) = (
                o[0] - truth[(r * steps + k) * 2],
                o[1] - truth[(r * steps + k) * 2 + 1],
            );
            let d = &mut dout[row..row + OUT_COLS];
            d[0] = (dx as f64 * coef) as f32;
            d[1] = (dy as f64 * coef) as f32;
            d[2] = 0.0;
            d[3] = 0.0;
            d[4] = 0.0;
        }
    }
    total / norm_rows as f64
}

/// Negative log-likelihood of the bivariate Gaussian, eq. (4): summed over the steps,
/// averaged over samples (natural log, positions in metres, `ln 2π` included so that values
/// match [`trajrisk_core::Gaussian2::nll`]). Writes the gradient w.r.t. all five columns.
pub fn nll(
    out: &[f32],
    truth: &[f32],
    steps: usize,
    rows: usize,
    norm_rows: usize,
    dout: &mut [f32],
) -> f64 {
    let ln_2pi = (2.0 * std::f64::consts::PI).ln();
    let inv_n = 1.0 / norm_rows as f64;
    let mut total = 0.0;
    for k in 0..steps {
        for r in 0..rows {
            let row = (k * rows + r) * OUT_COLS;
            let o = &out[row..row + OUT_COLS];
            let (lsx, lsy, rho) = (o[2] as f64, o[3] as f64, o[4] as f64);
            let zx = (truth[(r * steps + k) * 2] as f64 - o[0] as f64) * (-lsx).exp();
            let zy = (truth[(r * steps + k) * 2 + 1] as f64 - o[1] as f64) * (-lsy).exp();
            let q = 1.0 - rho * rho;
            let z = zx * zx + zy * zy - 2.0 * rho * zx * zy;
            total += ln_2pi + lsx + lsy + 0.5 * q.ln() + z / (2.0 * q);
            let d = &mut dout[row..row + OUT_COLS];
            // d/dmu_x = -(zx - rho zy) / (q sigma_x); d/dln sigma_x = 1 - zx (zx - rho zy) / q.
            d[0] = (-(zx - rho * zy) / q * (-lsx).exp() * inv_n) as f32;
            d[1] = (-(zy - rho * zx) / q * (-lsy).exp() * inv_n) as f32;
            d[2] = ((1.0 - zx * (zx - rho * zy) / q) * inv_n) as f32;
            d[3] = ((1.0 - zy * (zy - rho * zx) / q) * inv_n) as f32;
            d[4] = ((-rho / q - zx * zy / q + rho * z / (q * q)) * inv_n) as f32;
        }
    }
    total * inv_n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{Tolerance, check, random_vec, rng};

    fn sample(rows: usize, steps: usize) -> (Vec<f32>, Vec<f32>) {
        let mut r = rng(21);
        let mut out = random_vec(&mut r, steps * rows * 5, 1.0);
        for row in out.chunks_exact_mut(5) {
            row[4] *= 0.9;
        }
        (out, random_vec(&mut r, rows * steps * 2, 2.0))
    }

    #[test]
    fn nll_matches_core_and_its_gradient() {
        let (rows, steps) = (3, 4);
        let (mut out, truth) = sample(rows, steps);
        let mut d = vec![0.0; out.len()];
        let value = nll(&out, &truth, steps, rows, rows, &mut d);
        let mut want = 0.0;
        for k in 0..steps {
            for r in 0..rows {
                let o = &out[(k * rows + r) * 5..];
                let g = trajrisk_core::Gaussian2 {
                    mu_x_m: o[0] as f64,
                    mu_y_m: o[1] as f64,
                    sigma_x_m: (o[2] as f64).exp(),
                    sigma_y_m: (o[3] as f64).exp(),
                    rho: o[4] as f64,
                };
                want += g.nll(
                    truth[(r * steps + k) * 2] as f64,
                    truth[(r * steps + k) * 2 + 1] as f64,
                );
            }
        }
        assert!((value - want / rows as f64).abs() < 1e-9 * want.abs().max(1.0));
        let mut scratch = vec![0.0; out.len()];
        check(
            "nll",
            &mut out,
            &d,
            |o| nll(o, &truth, steps, rows, rows, &mut scratch),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 100,
            },
        );
    }

    #[test]
    fn rmse_gradient_and_exact_prediction_stays_finite() {
        let (rows, steps) = (3, 4);
        let (mut out, truth) = sample(rows, steps);
        let mut d = vec![0.0; out.len()];
        rmse(&out, &truth, steps, rows, rows, &mut d);
        let mut scratch = vec![0.0; out.len()];
        check(
            "rmse",
            &mut out,
            &d,
            |o| rmse(o, &truth, steps, rows, rows, &mut scratch),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-5,
                max_checks: 100,
            },
        );
        // A perfect prediction: loss sqrt(eps), gradient zero, nothing NaN.
        for k in 0..steps {
            for r in 0..rows {
                out[(k * rows + r) * 5] = truth[(r * steps + k) * 2];
                out[(k * rows + r) * 5 + 1] = truth[(r * steps + k) * 2 + 1];
            }
        }
        let v = rmse(&out, &truth, steps, rows, rows, &mut d);
        assert!((v - RMSE_EPS_M2.sqrt()).abs() < 1e-6 && d.iter().all(|g| g.is_finite()));
    }

    #[test]
    fn nll_is_finite_at_the_clamp_limits() {
        let out = [0.0, 0.0, -8.0, 8.0, 0.999, 0.0, 0.0, 8.0, -8.0, -0.999];
        let truth = [100.0, -100.0, 100.0, -100.0];
        let mut d = vec![0.0; 10];
        let v = nll(&out, &truth, 2, 1, 1, &mut d);
        assert!(v.is_finite() && d.iter().all(|g| g.is_finite()));
    }
}
