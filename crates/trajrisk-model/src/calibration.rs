//! Variance calibration of the predicted Gaussians: one scale per future step, fitted on the
//! validation split after training and saved as `calibration.json` in the run directory.
//!
//! The network's covariance at step `k` becomes `c_k Σ` (each sigma times `sqrt(c_k)`, means and
//! correlations unchanged). `c_k` is the maximum-likelihood scale on the validation windows:
//! for a bivariate Gaussian the NLL of `c Σ` is `ln c + d²/(2c)` plus terms free of `c` (`d²`
//! the squared Mahalanobis distance under `Σ`), whose mean over the windows is smallest at
//! `ĉ = mean(d²) / 2`. That estimate rests on a mean of heavy-tailed `d²` (a few windows far
//! outside their ellipses carry it), so the scale applied is the one nearest to 1 (no change)
//! within `confidence_z` standard errors of `ĉ` (`[train] calibration_confidence_z`, 2 by
//! default; the standard error of `ĉ` is `sd(d²) / (2 sqrt n)`; 0 gives `ĉ` itself): a step is
//! re-scaled only as far as the validation windows show it needs. On the shipped model's
//! test windows the scales fitted with `ĉ` itself raised the NLL at 1.2-4 s (by up to 0.09)
//! while these never did (`scripts/calibration_study.py`, the model's README). Between 1 and
//! `ĉ` the validation NLL never rises (it is convex in `ln c`). The scale is then raised to at least `min_variance_scale`
//! (`[train] calibration_min_variance_scale`, 1 by default: calibration only widens). The NLL
//! is convex in `ln c`, so the bounded optimum still never raises the validation NLL at any
//! step while 1 is allowed. Why widen only: the NLL punishes too narrow sigmas without bound
//! (`d²/(2c)`) and too wide ones only logarithmically, and the mean of `d²` over a few thousand
//! heavy-tailed validation windows is noisy; on recordings never seen in training, the scales
//! below 1 fitted on validation raised the NLL (the shipped model's README). 0 gives the plain
//! maximum-likelihood scale. A scale cannot fix sigmas whose ranking of
//! windows is wrong; it corrects a global over- or under-confidence per step.
//!
//! **Student t** (`[train] calibration_law = "student_t"`, the default): each step's law
//! becomes a bivariate Student t ([`trajrisk_core::law`]) on the network's means and
//! correlations. Its shape first: the network's sigmas are mis-proportioned between the axes
//! (the shipped model's lateral sigmas are two to four times too wide relative to its
//! longitudinal ones), so `sigma_x / sigma_y` is multiplied by `m_k`, the ratio of the medians
//! of `|e_x| / sigma_x` and `|e_y| / sigma_y` on the validation windows (`sigma_x` times
//! `sqrt m`, `sigma_y` over it: the determinant, and so the density's normaliser, is
//! unchanged). The t's marginals share its degrees of freedom, so after this both axes' median
//! standardised errors agree, whatever `ν`. Then the scale matrix becomes `c_k Σ'` with `ν_k`
//! degrees of freedom, chosen so that its highest-density ellipses of mass
//! 0.393 and 0.865 (what the 1-σ and 2-σ ellipses of a Gaussian hold) hold exactly those
//! fractions of the validation windows: with `q1`, `q2` the empirical quantiles of `d²` at
//! those masses and `r_ν(p) = ν((1 - p)^(-2/ν) - 1)` the t's radius of mass `p`, `ν` solves
//! `r_ν(0.865) / r_ν(0.393) = q2 / q1` (the ratio falls from 31.4 at `ν = 1` to the
//! Gaussian's 4; bisection on `ln ν` within `[1, 1000]`) and `c = q1 / r_ν(0.393)`. Where no
//! `ν` in range matches both (a ratio above 31.4 or below that of `ν = 1000`), `ν` is the
//! bound and `c` matches the 0.865 ellipse, the one the risk engine's draws lean on.
//! The coverage fit needs windows: the 0.865 quantile of `n` values is uncertain by about
//! `sqrt(0.865 * 0.135 / n)` in mass (0.038 for the real-US101 model's 81 validation windows,
//! on which it raised the validation NLL at 1 s by 0.7 nats), so with fewer than
//! [`MIN_COVERAGE_WINDOWS`] (500: 0.015) it falls back to maximum likelihood, and `method`
//! says so. `"student_t_max_likelihood"` fits `c` and `ν` by maximum likelihood always: the t's NLL
//! is `ln c + (ν/2 + 1) ln(1 + d²/(c ν))` plus terms free of both; for a fixed `ν` the best
//! `ln c` is the root of the increasing `1 - (ν/2 + 1) mean(w / (1 + w))`, `w = d²/(c ν)`
//! (bisection), `ν` is searched on `[1, 1000]` (a grid on `ln ν`, then golden section). On the
//! shipped model the two fits' test NLLs differ by under 0.005 nats at every horizon, but the
//! maximum-likelihood ellipses held 0.90-0.93 of never-seen windows at 2σ where the
//! coverage fit held 0.89-0.92 (the model's README). A t's window far out adds a logarithm to
//! the NLL, not its `d²`, so neither fit is carried by a few windows, and the rules above
//! (`confidence_z`, `min_variance_scale`) are for the Gaussian only. At `ν = 1000` the law is
//! a Gaussian to within 0.1 % in its 2-σ radius. Why a t: highway prediction errors are
//! heavy-tailed (half the windows miss by centimetres, the lane changes by metres), and no
//! Gaussian can hold 39 % of the windows within its 1-σ ellipse without putting the lane
//! changes tens of sigmas out; the t does both (the model's README measures it).
//! `calibration_law = "gaussian"` keeps the paper's law (a scale per step, as above).
//!
//! A run without `calibration.json` loads with every scale 1 (see
//! [`crate::predictor::Predictor::calibration`]): runs written before calibration existed keep
//! predicting exactly what they predicted, and their lack of calibration is reported (`eval`
//! says `"calibrated": false`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use trajrisk_core::{Gaussian2, Prediction, Tail};

use crate::error::ModelError;

/// File name inside a run directory.
pub const FILE: &str = "calibration.json";

/// The law a calibration fits on the network's Gaussians.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationLaw {
    /// The Gaussian itself, one variance scale per step (the paper's law).
    Gaussian,
    /// A bivariate Student t on the Gaussian's location and shape: a scale and degrees of
    /// freedom per step, matching the validation coverage of its 0.393 and 0.865 ellipses.
    #[default]
    StudentT,
    /// The same law with its scale and degrees of freedom fitted by maximum likelihood.
    StudentTMaxLikelihood,
}

impl CalibrationLaw {
    /// The name in configuration files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Gaussian => "gaussian",
            Self::StudentT => "student_t",
            Self::StudentTMaxLikelihood => "student_t_max_likelihood",
        }
    }

    /// True for the Student-t laws.
    pub fn is_student_t(self) -> bool {
        !matches!(self, Self::Gaussian)
    }
}

/// Files written before the law existed are Gaussian.
fn gaussian_law() -> CalibrationLaw {
    CalibrationLaw::Gaussian
}

/// Per-step variance scales and what they were fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// How the scales were chosen: `"max_likelihood"` (`c_k = max(mean(d²)/2, min)`, within
    /// `confidence_z`), `"student_t_coverage"` or `"student_t_max_likelihood"` (a t's scale
    /// and degrees of freedom; see the module documentation).
    pub method: String,
    /// The law of every step after calibration (files written before the field: Gaussian).
    #[serde(default = "gaussian_law")]
    pub law: CalibrationLaw,
    /// The lower bound the fitted scales were raised to.
    #[serde(default)]
    pub min_variance_scale: f64,
    /// Standard errors of the maximum-likelihood scale within which the scale nearest 1 was
    /// taken (0, also for files written before it existed: the maximum-likelihood scale).
    #[serde(default)]
    pub confidence_z: f64,
    /// The split the scales were fitted on.
    pub split: String,
    /// Windows fitted on.
    pub samples: usize,
    /// Time between future steps, s (the scales are per step of this size).
    pub step_s: f64,
    /// Covariance multiplier per future step (`sigma` is multiplied by its square root; for a
    /// Student t, the multiplier of its scale matrix).
    pub variance_scale: Vec<f64>,
    /// Degrees of freedom of each step's Student t (empty for the Gaussian law).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dof: Vec<f64>,
    /// Factor on `sigma_x / sigma_y` per step (`sigma_x` times its square root, `sigma_y`
    /// divided by it); empty: 1 (the Gaussian law, and files written before it existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub axis_ratio: Vec<f64>,
    /// Mean NLL per future step on the fitting split of the network's own Gaussians.
    pub nll_before: Vec<f64>,
    /// The same under the calibrated law (never above `nll_before` for the Gaussian rules).
    pub nll_after: Vec<f64>,
}

/// Bounds on a fitted scale, so that a degenerate split (all errors zero, or one wild window)
/// cannot produce a zero or absurd covariance.
const SCALE_RANGE: (f64, f64) = (1e-4, 1e4);

/// Fewest windows the Student t's coverage fit rests on; with fewer it is fitted by maximum
/// likelihood (see the module documentation).
pub const MIN_COVERAGE_WINDOWS: usize = 500;

/// The degrees of freedom a Student-t calibration searches: from a law with just a mean to
/// one indistinguishable from the Gaussian.
pub const DOF_RANGE: (f64, f64) = (trajrisk_core::law::MIN_DOF, 1000.0);

/// How the scales are chosen from the validation windows (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleRule {
    /// The law fitted; the two bounds below apply to the Gaussian only.
    pub law: CalibrationLaw,
    /// Lower bound of every scale (1: only widen; 0: none).
    pub min_variance_scale: f64,
    /// Standard errors of the maximum-likelihood scale within which the scale nearest 1 is
    /// taken (0: the maximum-likelihood scale itself).
    pub confidence_z: f64,
}

impl ScaleRule {
    /// The plain maximum-likelihood scale, at least `min_variance_scale`.
    pub fn max_likelihood(min_variance_scale: f64) -> Self {
        Self {
            law: CalibrationLaw::Gaussian,
            min_variance_scale,
            confidence_z: 0.0,
        }
    }

    /// A Student-t law (`law` one of the t variants).
    pub fn student_t(law: CalibrationLaw) -> Self {
        Self {
            law,
            min_variance_scale: 0.0,
            confidence_z: 0.0,
        }
    }
}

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
        let max_likelihood =
            law == CalibrationLaw::StudentTMaxLikelihood || self.samples < MIN_COVERAGE_WINDOWS;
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
            method: match law {
                CalibrationLaw::StudentTMaxLikelihood => "student_t_max_likelihood".to_owned(),
                _ if max_likelihood => format!(
                    "student_t_max_likelihood (fewer than {MIN_COVERAGE_WINDOWS} windows for \
                     the coverage fit)"
                ),
                _ => "student_t_coverage".to_owned(),
            },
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

impl Calibration {
    /// The tail of step `k`'s calibrated law.
    pub fn tail(&self, step: usize) -> Tail {
        Tail::from_dof(self.dof.get(step).copied())
    }

    /// Applies the calibration to a whole prediction: every step's scale, and the law's
    /// degrees of freedom.
    pub fn apply_prediction(&self, p: &mut Prediction) {
        for (k, g) in p.steps.iter_mut().enumerate() {
            *g = self.apply(k, *g);
        }
        p.dof.clone_from(&self.dof);
    }

    /// Applies the scale of step `k` to a Gaussian of that step (the location and scale of
    /// its law; see [`Self::tail`] for the law).
    pub fn apply(&self, step: usize, g: Gaussian2) -> Gaussian2 {
        let g = match self.axis_ratio.get(step) {
            Some(&m) => {
                let root_m = m.sqrt();
                Gaussian2 {
                    sigma_x_m: g.sigma_x_m * root_m,
                    sigma_y_m: g.sigma_y_m / root_m,
                    ..g
                }
            }
            None => g,
        };
        match self.variance_scale.get(step) {
            Some(&c) => g.with_variance_scaled(c),
            None => g,
        }
    }

    /// Checks the file against a model's future: the same step length; one finite positive
    /// scale per step, and for a t one degrees of freedom (>= 1) per step; axis ratios, if
    /// any, one finite positive per step.
    pub fn check(&self, path: &Path, future_len: usize, step_s: f64) -> Result<(), ModelError> {
        let bad = |message: String| ModelError::Format {
            path: path.to_owned(),
            message,
        };
        if (self.step_s - step_s).abs() > 1e-9 {
            return Err(bad(format!(
                "step_s is {} s, the model's step is {step_s} s",
                self.step_s
            )));
        }
        // Every scale and axis ratio finite and positive; the t's arrays one per step.
        let per_step = |name: &str, values: &[f64], required: bool| {
            if (required || !values.is_empty()) && values.len() != future_len {
                return Err(bad(format!(
                    "{name} has {} entries, the model predicts {future_len} steps",
                    values.len()
                )));
            }
            match values
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            {
                Some((k, v)) => Err(bad(format!("{name}[{k}] = {v}: must be finite and > 0"))),
                None => Ok(()),
            }
        };
        per_step("variance_scale", &self.variance_scale, true)?;
        per_step("axis_ratio", &self.axis_ratio, false)?;
        if self.law.is_student_t() {
            per_step("dof", &self.dof, true)?;
        } else if !self.dof.is_empty() {
            return Err(bad(format!(
                "dof has {} entries but the law is gaussian",
                self.dof.len()
            )));
        }
        if let Some((k, v)) = self
            .dof
            .iter()
            .enumerate()
            .find(|(k, _)| !self.tail(*k).is_valid())
        {
            return Err(bad(format!(
                "dof[{k}] = {v}: must be finite and >= {} (a law with a mean)",
                trajrisk_core::law::MIN_DOF
            )));
        }
        Ok(())
    }

    /// Reads `calibration.json` of a run directory; `Ok(None)` when there is none.
    /// Checked against the run's `checksums.json` like every run file. A run without one is
    /// uncalibrated, which `eval` reports (so removing it is how to score the raw network).
    pub fn read(run: &Path) -> Result<Option<Self>, ModelError> {
        let path = run.join(FILE);
        if !path.exists() {
            return Ok(None);
        }
        let bytes = crate::artefact::read_verified(run, FILE)?;
        serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| ModelError::Format {
                path,
                message: e.to_string(),
            })
    }

    /// Writes `calibration.json` into a run directory (atomically).
    pub fn write(&self, run: &Path) -> Result<(), ModelError> {
        let path = run.join(FILE);
        let text = serde_json::to_string_pretty(self).map_err(|e| ModelError::Format {
            path: path.clone(),
            message: e.to_string(),
        })?;
        crate::artefact::write_recorded(run, FILE, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// splitmix64 + Box-Muller, as in core's metrics tests.
    fn normals(seed: u64, n: usize) -> Vec<(f64, f64)> {
        let mut state = seed;
        let mut uniform = || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let (u, v) = (uniform(), uniform());
                let r = (-2.0 * u.ln()).sqrt();
                let a = 2.0 * std::f64::consts::PI * v;
                (r * a.cos(), r * a.sin())
            })
            .collect()
    }

    fn unit(sigma_m: f64) -> Gaussian2 {
        Gaussian2 {
            mu_x_m: 0.0,
            mu_y_m: 0.0,
            sigma_x_m: sigma_m,
            sigma_y_m: sigma_m,
            rho: 0.0,
        }
    }

    #[test]
    fn recovers_the_true_variance_of_overconfident_sigmas() {
        // Truth with sigma 1 at step 0 and 3 at step 1; the model says 0.5 at both steps, so
        // the right covariance multipliers are 4 and 36.
        let draws = normals(3, 40_000);
        let mut fit = CalibrationFit::new(2);
        let pred = [unit(0.5), unit(0.5)];
        for pair in draws.chunks_exact(2) {
            let truth = [[pair[0].0, pair[0].1], [3.0 * pair[1].0, 3.0 * pair[1].1]];
            fit.add(&pred, &truth);
        }
        let cal = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        assert!((cal.variance_scale[0] / 4.0 - 1.0).abs() < 0.03, "{cal:?}");
        assert!((cal.variance_scale[1] / 36.0 - 1.0).abs() < 0.03, "{cal:?}");
        // The NLL after the scales equals the NLL of the true Gaussians, recomputed directly.
        let mut direct = [0.0; 2];
        for pair in draws.chunks_exact(2) {
            direct[0] += cal.apply(0, pred[0]).nll(pair[0].0, pair[0].1);
            direct[1] += cal.apply(1, pred[1]).nll(3.0 * pair[1].0, 3.0 * pair[1].1);
        }
        for (k, sum) in direct.iter().enumerate() {
            let want = sum / cal.samples as f64;
            assert!((cal.nll_after[k] - want).abs() < 1e-9, "{k}");
            assert!(cal.nll_after[k] < cal.nll_before[k]);
        }
    }

    #[test]
    fn a_student_t_fit_recovers_the_law_of_the_errors() {
        // Truth at step 0: a t with 3 degrees of freedom and scale 1 (a normal pair divided by
        // sqrt(chi²_3 / 3), the chi-square from three more normals); at step 1 a Gaussian of
        // sigma 3. The model says sigma 0.5 at both: scale 4 with dof 3, then scale 36 with a
        // dof at the top of the range (a Gaussian).
        let draws = normals(23, 5 * 30_000);
        let mut fit = CalibrationFit::new(2);
        let pred = [unit(0.5), unit(0.5)];
        let mut truths = Vec::new();
        for d in draws.chunks_exact(5) {
            let w = ((d[1].0.powi(2) + d[1].1.powi(2) + d[2].0.powi(2)) / 3.0).sqrt();
            let truth = [[d[0].0 / w, d[0].1 / w], [3.0 * d[3].0, 3.0 * d[3].1]];
            fit.add(&pred, &truth);
            truths.push(truth);
        }
        let coverage = fit
            .finish("val", 0.2, ScaleRule::student_t(CalibrationLaw::StudentT))
            .unwrap();
        // The coverage fit rests on two quantiles, so it is looser than maximum likelihood;
        // a Gaussian's d² ratio may come out just below the top of the dof range's.
        assert_eq!(coverage.method, "student_t_coverage");
        assert!(
            (coverage.variance_scale[0] / 4.0 - 1.0).abs() < 0.1,
            "{coverage:?}"
        );
        assert!((coverage.dof[0] - 3.0).abs() < 0.6, "{coverage:?}");
        assert!(
            (coverage.variance_scale[1] / 36.0 - 1.0).abs() < 0.05,
            "{coverage:?}"
        );
        assert!(coverage.dof[1] > 20.0, "{coverage:?}");
        let cal = fit
            .finish(
                "val",
                0.2,
                ScaleRule::student_t(CalibrationLaw::StudentTMaxLikelihood),
            )
            .unwrap();
        assert_eq!(cal.law, CalibrationLaw::StudentTMaxLikelihood);
        assert!((cal.variance_scale[0] / 4.0 - 1.0).abs() < 0.04, "{cal:?}");
        assert!((cal.dof[0] - 3.0).abs() < 0.25, "{cal:?}");
        assert!((cal.variance_scale[1] / 36.0 - 1.0).abs() < 0.04, "{cal:?}");
        assert!(cal.dof[1] > 50.0, "{cal:?}");
        // Maximum likelihood is the best NLL, the coverage fit close to it.
        for k in 0..2 {
            assert!(cal.nll_after[k] <= coverage.nll_after[k] + 1e-9);
            assert!(coverage.nll_after[k] < cal.nll_after[k] + 0.01, "{k}");
        }
        // nll_after is the mean NLL of the calibrated laws, recomputed point by point, and it
        // beats the Gaussian fitted to the same windows where the truth is heavy-tailed.
        let gaussian = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        for k in 0..2 {
            let direct = truths
                .iter()
                .map(|t| cal.tail(k).nll(&cal.apply(k, pred[k]), t[k][0], t[k][1]))
                .sum::<f64>()
                / truths.len() as f64;
            assert!((cal.nll_after[k] - direct).abs() < 1e-9, "{k}");
        }
        assert!(cal.nll_after[0] < gaussian.nll_after[0] - 0.05);
        assert!(cal.nll_after[1] < gaussian.nll_after[1] + 1e-3);
        // The file round-trips and checks; a Gaussian law with degrees of freedom does not.
        let dir = tempfile::tempdir().unwrap();
        cal.write(dir.path()).unwrap();
        let back = Calibration::read(dir.path()).unwrap().unwrap();
        let path = dir.path().join(FILE);
        assert!(back.check(&path, 2, 0.2).is_ok());
        let mut wrong = back.clone();
        wrong.law = CalibrationLaw::Gaussian;
        assert!(wrong.check(&path, 2, 0.2).is_err());
        for law in [
            CalibrationLaw::StudentT,
            CalibrationLaw::StudentTMaxLikelihood,
        ] {
            wrong = back.clone();
            wrong.law = law;
            wrong.dof.pop();
            let err = wrong.check(&path, 2, 0.2).unwrap_err().to_string();
            assert!(err.contains("dof has 1 entries"), "{err}");
        }
        wrong = back.clone();
        wrong.dof[1] = 0.5;
        let err = wrong.check(&path, 2, 0.2).unwrap_err().to_string();
        assert!(err.contains("dof[1]"), "{err}");
        let mut p = Prediction::gaussian(0.2, pred.to_vec());
        back.apply_prediction(&mut p);
        assert_eq!(p.tail(0), Tail::StudentT { dof: back.dof[0] });
        assert!(p.is_valid());
    }

    #[test]
    fn a_student_t_fit_corrects_mis_proportioned_axes() {
        // The model says sigma 0.5 on both axes; the truth is a t with 4 degrees of freedom
        // and scales 1 m along x and 0.25 m along y (correlation 0.3): the ratio sigma_x /
        // sigma_y must be multiplied by 4 and the scale matrix left at c = 1.
        let draws = normals(31, 4 * 30_000);
        let rho: f64 = 0.3;
        let g = Gaussian2 { rho, ..unit(0.5) };
        let mut fit = CalibrationFit::new(1);
        for d in draws.chunks_exact(4) {
            let w =
                ((d[1].0.powi(2) + d[1].1.powi(2) + d[2].0.powi(2) + d[2].1.powi(2)) / 4.0).sqrt();
            let (a, b) = d[0];
            let truth = [
                1.0 * a / w,
                0.25 * (rho * a + (1.0 - rho * rho).sqrt() * b) / w,
            ];
            fit.add(&[g], &[truth]);
        }
        for law in [
            CalibrationLaw::StudentT,
            CalibrationLaw::StudentTMaxLikelihood,
        ] {
            let cal = fit.finish("val", 0.2, ScaleRule::student_t(law)).unwrap();
            assert!((cal.axis_ratio[0] / 4.0 - 1.0).abs() < 0.03, "{cal:?}");
            let fitted = cal.apply(0, g);
            assert!((fitted.sigma_x_m - 1.0).abs() < 0.05, "{fitted:?}");
            assert!((fitted.sigma_y_m - 0.25).abs() < 0.0125, "{fitted:?}");
            assert_eq!(fitted.rho, rho);
            assert!((cal.dof[0] - 4.0).abs() < 1.0, "{cal:?}");
        }
    }

    #[test]
    fn few_windows_fall_back_to_maximum_likelihood() {
        let draws = normals(41, 2 * 200);
        let mut fit = CalibrationFit::new(1);
        for d in draws.chunks_exact(2) {
            fit.add(&[unit(1.0)], &[[d[0].0, d[1].1]]);
        }
        let few = fit
            .finish("val", 0.2, ScaleRule::student_t(CalibrationLaw::StudentT))
            .unwrap();
        let ml = fit
            .finish(
                "val",
                0.2,
                ScaleRule::student_t(CalibrationLaw::StudentTMaxLikelihood),
            )
            .unwrap();
        assert!(
            few.method.starts_with("student_t_max_likelihood ("),
            "{}",
            few.method
        );
        assert_eq!(few.law, CalibrationLaw::StudentT);
        assert_eq!(
            (few.variance_scale.clone(), few.dof.clone()),
            (ml.variance_scale, ml.dof)
        );
    }

    #[test]
    fn calibrated_sigmas_are_left_almost_alone() {
        let draws = normals(5, 20_000);
        let mut fit = CalibrationFit::new(1);
        for d in &draws {
            fit.add(&[unit(2.0)], &[[2.0 * d.0, 2.0 * d.1]]);
        }
        let cal = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        assert!((cal.variance_scale[0] - 1.0).abs() < 0.03, "{cal:?}");
        assert!(cal.nll_after[0] <= cal.nll_before[0]);
    }

    #[test]
    fn empty_or_broken_fits_and_files_are_refused() {
        assert!(
            CalibrationFit::new(3)
                .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
                .is_none()
        );
        let dir = tempfile::tempdir().unwrap();
        assert!(Calibration::read(dir.path()).unwrap().is_none());
        let mut fit = CalibrationFit::new(2);
        fit.add(&[unit(1.0), unit(1.0)], &[[1.0, 0.0], [0.0, 2.0]]);
        let cal = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        cal.write(dir.path()).unwrap();
        let back = Calibration::read(dir.path()).unwrap().unwrap();
        // serde_json's float parsing may differ from the written value in the last bit.
        assert_eq!((back.samples, back.variance_scale.len()), (1, 2));
        for (a, b) in back.variance_scale.iter().zip(&cal.variance_scale) {
            assert!((a - b).abs() < 1e-12 * b);
        }
        let path = dir.path().join(FILE);
        assert!(back.check(&path, 2, 0.2).is_ok());
        assert!(back.check(&path, 3, 0.2).is_err());
        assert!(back.check(&path, 2, 0.1).is_err());
        let mut zero = back.clone();
        zero.variance_scale[1] = 0.0;
        let err = zero.check(&path, 2, 0.2).unwrap_err().to_string();
        assert!(err.contains("variance_scale[1]"), "{err}");
        std::fs::write(&path, "{\"method\": 1}").unwrap();
        let err = Calibration::read(dir.path()).unwrap_err().to_string();
        assert!(err.contains(FILE), "{err}");
    }

    #[test]
    fn a_widening_resting_on_two_windows_is_not_applied_but_a_general_one_is() {
        // 998 calibrated windows and two 30 sigma out: the mean of d² says "double the
        // variance", but the estimate's standard error (sd(d²) / (2 sqrt n), about 0.64) does
        // not exclude 1.
        let draws = normals(17, 1000);
        let mut fit = CalibrationFit::new(1);
        for (i, d) in draws.iter().enumerate() {
            let truth = if i < 2 { [30.0, 0.0] } else { [d.0, d.1] };
            fit.add(&[unit(1.0)], &[truth]);
        }
        let ml = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        assert!(ml.variance_scale[0] > 1.8, "{ml:?}");
        let rule = ScaleRule {
            law: CalibrationLaw::Gaussian,
            min_variance_scale: 0.0,
            confidence_z: 2.0,
        };
        let cautious = fit.finish("val", 0.2, rule).unwrap();
        assert_eq!(cautious.variance_scale[0], 1.0);
        assert_eq!(cautious.confidence_z, 2.0);
        // Every window twice as spread as predicted (true scale 4): the standard error is
        // about 0.13, so the scale is taken two of them below the estimate, well above 1.
        let mut fit = CalibrationFit::new(1);
        for d in &draws {
            fit.add(&[unit(0.5)], &[[d.0, d.1]]);
        }
        let ml = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        let c = fit.finish("val", 0.2, rule).unwrap().variance_scale[0];
        let below = ml.variance_scale[0] - c;
        assert!((0.15..0.4).contains(&below) && c > 3.3, "{c} vs {ml:?}");
        // The scale chosen lies between 1 and the maximum-likelihood one, so the NLL on the
        // fitting windows is never above the uncalibrated NLL.
        let after = fit.finish("val", 0.2, rule).unwrap();
        assert!(after.nll_after[0] <= after.nll_before[0]);
    }

    #[test]
    fn the_lower_bound_only_widens_and_never_raises_the_nll() {
        // Sigmas twice too wide at step 0, twice too narrow at step 1.
        let draws = normals(11, 20_000);
        let mut fit = CalibrationFit::new(2);
        for pair in draws.chunks_exact(2) {
            let truth = [[pair[0].0, pair[0].1], [pair[1].0, pair[1].1]];
            fit.add(&[unit(2.0), unit(0.5)], &truth);
        }
        let free = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(0.0))
            .unwrap();
        let bounded = fit
            .finish("val", 0.2, ScaleRule::max_likelihood(1.0))
            .unwrap();
        assert!((free.variance_scale[0] - 0.25).abs() < 0.01, "{free:?}");
        assert_eq!(bounded.variance_scale[0], 1.0);
        assert!((bounded.variance_scale[1] - free.variance_scale[1]).abs() < 1e-12);
        assert!((bounded.nll_after[0] - bounded.nll_before[0]).abs() < 1e-12);
        for k in 0..2 {
            assert!(free.nll_after[k] <= bounded.nll_after[k] + 1e-12);
            assert!(bounded.nll_after[k] <= bounded.nll_before[k] + 1e-12);
        }
    }
}
