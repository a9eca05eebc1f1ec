//! Fitting a calibration: the squared Mahalanobis distances and NLLs of the validation
//! windows collected per step, then the Gaussian's variance scale or the Student t's axis
//! ratio, scale and degrees of freedom (the rules are in the module documentation of
//! [`crate::calibration`]).

use trajrisk_core::{Gaussian2, Tail};

use super::{Calibration, CalibrationLaw, DOF_RANGE, MIN_COVERAGE_WINDOWS, SCALE_RANGE, ScaleRule};

/// Collects squared Mahalanobis distances and NLLs per step, then fits the scales.
#[derive(Debug, Clone)]
pub struct CalibrationFit {
    sum_d2: Vec<f64>,
    sum_d4: Vec<f64>,
    sum_nll: Vec<f64>,
    /// Every window's standardised errors and correlation per step, `(e_x / sigma_x, e_y /
    /// sigma_y, rho)` (the t's fit is not a function of a few sums).
    z: Vec<Vec<[f64; 3]>>,
    samples: usize,
}

impl CalibrationFit {
    /// An empty fit for futures of `steps` steps.
    pub fn new(steps: usize) -> Self {
        Self {
            sum_d2: vec![0.0; steps],
            sum_d4: vec![0.0; steps],
            sum_nll: vec![0.0; steps],
            z: vec![Vec::new(); steps],
            samples: 0,
        }
    }

    /// Adds one window: its Gaussians and true positions per step, m.
    pub fn add(&mut self, pred: &[Gaussian2], truth_m: &[[f64; 2]]) {
        debug_assert_eq!(pred.len(), self.sum_d2.len());
        for (k, (g, t)) in pred.iter().zip(truth_m).enumerate() {
            let d2 = g.mahalanobis_sq(t[0], t[1]);
            self.sum_d2[k] += d2;
            self.sum_d4[k] += d2 * d2;
            self.sum_nll[k] += g.nll(t[0], t[1]);
            self.z[k].push([
                (t[0] - g.mu_x_m) / g.sigma_x_m,
                (t[1] - g.mu_y_m) / g.sigma_y_m,
                g.rho,
            ]);
        }
        self.samples += 1;
    }

    /// The scales chosen by `rule`; `None` without windows or with a non-finite sum.
    pub fn finish(&self, split: &str, step_s: f64, rule: ScaleRule) -> Option<Calibration> {
        if self.samples == 0 {
            return None;
        }
        if rule.law == CalibrationLaw::StudentT && self.samples < MIN_COVERAGE_WINDOWS {
            // Too few windows for a t's tail: the Gaussian's maximum-likelihood scale per step
            // (the module documentation says why, and what it measured).
            let mut gaussian = self.finish(split, step_s, ScaleRule::max_likelihood(0.0))?;
            gaussian.method = format!(
                "max_likelihood (fewer than {MIN_COVERAGE_WINDOWS} windows for the Student t's fit)"
            );
            return Some(gaussian);
        }
        if rule.law.is_student_t() {
            return self.finish_student_t(split, step_s, rule.law);
        }
        let n = self.samples as f64;
        let mut variance_scale = Vec::with_capacity(self.sum_d2.len());
        let mut nll_before = Vec::with_capacity(self.sum_d2.len());
        let mut nll_after = Vec::with_capacity(self.sum_d2.len());
        for ((&d2, &d4), &nll) in self.sum_d2.iter().zip(&self.sum_d4).zip(&self.sum_nll) {
            let mean_d2 = d2 / n;
            if !mean_d2.is_finite() || !d4.is_finite() || !nll.is_finite() {
                return None;
            }
            let ml = mean_d2 / 2.0;
            // Standard error of ml: the sample standard deviation of d² / (2 sqrt n).
            let var_d2 = if self.samples > 1 {
                ((d4 / n - mean_d2 * mean_d2) * n / (n - 1.0)).max(0.0)
            } else {
                f64::INFINITY
            };
            let half_width = rule.confidence_z * (var_d2 / n).sqrt() / 2.0;
            // The scale nearest 1 within the interval (ml itself when z = 0).
            let nearest_one = if rule.confidence_z > 0.0 {
                1.0f64.clamp(ml - half_width, ml + half_width)
            } else {
                ml
            };
            let c = nearest_one
                .max(rule.min_variance_scale)
                .clamp(SCALE_RANGE.0, SCALE_RANGE.1);
            let before = nll / n;
            // NLL under c Σ: + ln c (two sigmas, each + ln sqrt c) and d²/c instead of d².
            let after = before + c.ln() + 0.5 * mean_d2 * (1.0 / c - 1.0);
            variance_scale.push(c);
            nll_before.push(before);
            nll_after.push(after);
        }
        Some(Calibration {
            method: "max_likelihood".to_owned(),
            law: CalibrationLaw::Gaussian,
            min_variance_scale: rule.min_variance_scale,
            confidence_z: rule.confidence_z,
            split: split.to_owned(),
            samples: self.samples,
            step_s,
            variance_scale,
            dof: Vec::new(),
            axis_ratio: Vec::new(),
            nll_before,
            nll_after,
        })
    }

    /// Scale and degrees of freedom of a Student t per step, by maximum likelihood (see the
    /// module documentation).
    fn finish_student_t(
        &self,
        split: &str,
        step_s: f64,
        law: CalibrationLaw,
    ) -> Option<Calibration> {
        let n = self.samples as f64;
        let steps = self.z.len();
        let (mut variance_scale, mut dof) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
        let (mut nll_before, mut nll_after) =
            (Vec::with_capacity(steps), Vec::with_capacity(steps));
        let mut axis_ratio = Vec::with_capacity(steps);
        let max_likelihood = law == CalibrationLaw::StudentTMaxLikelihood;
        for (k, z) in self.z.iter().enumerate() {
            let before = self.sum_nll[k] / n;
            // The Gaussian NLL is `log_norm + d²/2`, log_norm = ln 2π + ln sqrt|Σ|; the axis
            // ratio leaves |Σ| unchanged.
            let log_norm = before - 0.5 * self.sum_d2[k] / n;
            if !before.is_finite()
                || !log_norm.is_finite()
                || z.iter().flatten().any(|v| !v.is_finite())
            {
                return None;
            }
            let m = median_ratio(z);
            let root_m = m.sqrt();
            let d2: Vec<f64> = z
                .iter()
                .map(|&[zx, zy, rho]| {
                    let (zx, zy) = (zx / root_m, zy * root_m);
                    (zx * zx - 2.0 * rho * zx * zy + zy * zy) / (1.0 - rho * rho)
                })
                .collect();
            let (c, nu, nll) = if max_likelihood {
                fit_student_t(&d2)
            } else {
                let (c, nu) = coverage_student_t(&d2);
                (c, nu, student_nll_terms(&d2, c, nu))
            };
            variance_scale.push(c);
            dof.push(nu);
            axis_ratio.push(m);
            nll_before.push(before);
            nll_after.push(log_norm + nll);
        }
        Some(Calibration {
            method: if max_likelihood {
                "student_t_max_likelihood"
            } else {
                "student_t_coverage"
            }
            .to_owned(),
            law,
            min_variance_scale: 0.0,
            confidence_z: 0.0,
            split: split.to_owned(),
            samples: self.samples,
            step_s,
            variance_scale,
            dof,
            axis_ratio,
            nll_before,
            nll_after,
        })
    }
}

/// `median(|z_x|) / median(|z_y|)` of one step's standardised errors, within
/// [`SCALE_RANGE`] (1 where either median is zero).
fn median_ratio(z: &[[f64; 3]]) -> f64 {
    let median_abs = |axis: usize| {
        let mut v: Vec<f64> = z.iter().map(|w| w[axis].abs()).collect();
        v.sort_by(f64::total_cmp);
        quantile(&v, 0.5)
    };
    let (x, y) = (median_abs(0), median_abs(1));
    if x > 0.0 && y > 0.0 {
        (x / y).clamp(SCALE_RANGE.0, SCALE_RANGE.1)
    } else {
        1.0
    }
}

/// The mean over `d2` of the t's NLL terms that depend on `c` and `ν`:
/// `ln c + (ν/2 + 1) mean(ln(1 + d²/(c ν)))`.
fn student_nll_terms(d2: &[f64], c: f64, nu: f64) -> f64 {
    let inv = 1.0 / (c * nu);
    let mean = d2.iter().map(|&v| (v * inv).ln_1p()).sum::<f64>() / d2.len() as f64;
    c.ln() + (0.5 * nu + 1.0) * mean
}

/// The scale maximising the t's likelihood for a fixed `ν`: the root in `ln c` of the
/// increasing `1 - (ν/2 + 1) mean(w / (1 + w))`, `w = d²/(c ν)`, within [`SCALE_RANGE`].
fn best_scale(d2: &[f64], nu: f64) -> f64 {
    let target = 1.0 / (0.5 * nu + 1.0);
    let share = |ln_c: f64| {
        let inv = 1.0 / (ln_c.exp() * nu);
        d2.iter()
            .map(|&v| {
                let w = v * inv;
                w / (1.0 + w)
            })
            .sum::<f64>()
            / d2.len() as f64
    };
    let (mut lo, mut hi) = (SCALE_RANGE.0.ln(), SCALE_RANGE.1.ln());
    // `share` falls as c grows: above the target the scale is too small.
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if share(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// The empirical quantile of `sorted` at `p` (linear interpolation between order statistics).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    let next = sorted[(i + 1).min(sorted.len() - 1)];
    sorted[i] + frac * (next - sorted[i])
}

/// `(c, ν)` of the t whose ellipses of mass 0.393 and 0.865 hold those fractions of `d2`
/// (see the module documentation).
fn coverage_student_t(d2: &[f64]) -> (f64, f64) {
    use trajrisk_core::metrics::{
        CALIBRATED_COVERAGE_1SIGMA as P1, CALIBRATED_COVERAGE_2SIGMA as P2,
    };
    let mut sorted = d2.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (q1, q2) = (quantile(&sorted, P1), quantile(&sorted, P2));
    let radius = |nu: f64, p: f64| Tail::StudentT { dof: nu }.radius_sq_for_mass(p);
    let ratio_of = |nu: f64| radius(nu, P2) / radius(nu, P1);
    let fits = |nu: f64, q: f64, p: f64| (q / radius(nu, p)).clamp(SCALE_RANGE.0, SCALE_RANGE.1);
    if !(q1 > 0.0 && q2 > 0.0) {
        // Degenerate windows (errors all zero): the lightest tail, the smallest scale.
        return (SCALE_RANGE.0, DOF_RANGE.1);
    }
    let ratio = q2 / q1;
    if ratio >= ratio_of(DOF_RANGE.0) {
        return (fits(DOF_RANGE.0, q2, P2), DOF_RANGE.0);
    }
    if ratio <= ratio_of(DOF_RANGE.1) {
        return (fits(DOF_RANGE.1, q2, P2), DOF_RANGE.1);
    }
    // The ratio falls as ν grows.
    let (mut lo, mut hi) = (DOF_RANGE.0.ln(), DOF_RANGE.1.ln());
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if ratio_of(mid.exp()) > ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let nu = (0.5 * (lo + hi)).exp().clamp(DOF_RANGE.0, DOF_RANGE.1);
    (fits(nu, q1, P1), nu)
}

/// `(c, ν, terms)`: the maximum-likelihood scale and degrees of freedom of a bivariate t for
/// squared Mahalanobis distances `d2`, and the mean of [`student_nll_terms`] there.
fn fit_student_t(d2: &[f64]) -> (f64, f64, f64) {
    let profile = |ln_nu: f64| {
        let nu = ln_nu.exp().clamp(DOF_RANGE.0, DOF_RANGE.1);
        let c = best_scale(d2, nu);
        (student_nll_terms(d2, c, nu), c, nu)
    };
    let (lo, hi) = (DOF_RANGE.0.ln(), DOF_RANGE.1.ln());
    const GRID: usize = 24;
    let grid: Vec<f64> = (0..=GRID)
        .map(|i| lo + (hi - lo) * i as f64 / GRID as f64)
        .collect();
    let values: Vec<f64> = grid.iter().map(|&g| profile(g).0).collect();
    let best = (0..=GRID)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    // Golden section between the grid neighbours of the best point.
    let (mut a, mut b) = (grid[best.saturating_sub(1)], grid[(best + 1).min(GRID)]);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - phi * (b - a), a + phi * (b - a));
    let (mut f1, mut f2) = (profile(x1).0, profile(x2).0);
    for _ in 0..40 {
        if f1 < f2 {
            b = x2;
            (x2, f2) = (x1, f1);
            x1 = b - phi * (b - a);
            f1 = profile(x1).0;
        } else {
            a = x1;
            (x1, f1) = (x2, f2);
            x2 = a + phi * (b - a);
            f2 = profile(x2).0;
        }
    }
    let candidates = [profile(0.5 * (a + b)), profile(grid[best])];
    let (terms, c, nu) = if candidates[0].0 <= candidates[1].0 {
        candidates[0]
    } else {
        candidates[1]
    };
    (c, nu, terms)
}
