//! Finite-difference gradient checks shared by the layer tests.
#![cfg(test)]

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A deterministic RNG for tests.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Uniform values in `(-scale, scale)`.
pub fn random_vec(rng: &mut ChaCha8Rng, len: usize, scale: f32) -> Vec<f32> {
    use rand::RngExt;
    (0..len).map(|_| rng.random_range(-scale..scale)).collect()
}

/// `sum_i w_i y_i` in f64: a scalar loss whose gradient w.r.t. `y` is `w`.
pub fn weighted_sum(y: &[f32], w: &[f32]) -> f64 {
    y.iter().zip(w).map(|(&a, &b)| a as f64 * b as f64).sum()
}

/// How a gradient check perturbs and what it forgives.
#[derive(Debug, Clone, Copy)]
pub struct Tolerance {
    /// Perturbation of each coordinate checked.
    pub eps: f32,
    /// Relative tolerance: `|a - n| <= rel * max(|a|, |n|) + abs`.
    pub rel: f64,
    /// Absolute tolerance added to it.
    pub abs: f64,
    /// Most coordinates checked (spread evenly).
    pub max_checks: usize,
}

/// Compares `analytic` with central differences of `loss` at up to `tol.max_checks`
/// coordinates of `x` (spread evenly), perturbing by `tol.eps`. Fails when
/// `|a - n| > tol.rel * max(|a|, |n|) + tol.abs` for any of them.
pub fn check(
    label: &str,
    x: &mut [f32],
    analytic: &[f32],
    mut loss: impl FnMut(&[f32]) -> f64,
    tol: Tolerance,
) {
    let Tolerance {
        eps,
        rel: tol_rel,
        abs: abs_tol,
        max_checks,
    } = tol;
    assert_eq!(x.len(), analytic.len(), "{label}: gradient length");
    let stride = (x.len() / max_checks.max(1)).max(1);
    let mut i = 0;
    while i < x.len() {
        let orig = x[i];
        x[i] = orig + eps;
        let plus = loss(x);
        x[i] = orig - eps;
        let minus = loss(x);
        x[i] = orig;
        let numeric = (plus - minus) / (2.0 * (eps as f64));
        let a = analytic[i] as f64;
        let err = (a - numeric).abs();
        assert!(
            err <= tol_rel * a.abs().max(numeric.abs()) + abs_tol,
            "{label}[{i}]: analytic {a:.6e} vs numeric {numeric:.6e}"
        );
        i += stride;
    }
}
