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
//! A run without `calibration.json` loads with every scale 1 (see
//! [`crate::predictor::Predictor::calibration`]): runs written before calibration existed keep
//! predicting exactly what they predicted, and their lack of calibration is reported (`eval`
//! says `"calibrated": false`).

use std::path::Path;

use serde::{Deserialize, Serialize};
use trajrisk_core::Gaussian2;

use crate::error::ModelError;

/// File name inside a run directory.
pub const FILE: &str = "calibration.json";

/// Per-step variance scales and what they were fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// How the scales were chosen: `"max_likelihood"` (`c_k = max(mean(d²)/2, min)`).
    pub method: String,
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
    /// Covariance multiplier per future step (`sigma` is multiplied by its square root).
    pub variance_scale: Vec<f64>,
    /// Mean NLL per future step on the fitting split before the scales.
    pub nll_before: Vec<f64>,
    /// The same after the scales (never above `nll_before`).
    pub nll_after: Vec<f64>,
}

/// Bounds on a fitted scale, so that a degenerate split (all errors zero, or one wild window)
/// cannot produce a zero or absurd covariance.
const SCALE_RANGE: (f64, f64) = (1e-4, 1e4);

/// How the scales are chosen from the validation windows (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleRule {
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
            min_variance_scale,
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
    samples: usize,
}

impl CalibrationFit {
    /// An empty fit for futures of `steps` steps.
    pub fn new(steps: usize) -> Self {
        Self {
            sum_d2: vec![0.0; steps],
            sum_d4: vec![0.0; steps],
            sum_nll: vec![0.0; steps],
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
        }
        self.samples += 1;
    }

    /// The scales chosen by `rule`; `None` without windows or with a non-finite sum.
    pub fn finish(&self, split: &str, step_s: f64, rule: ScaleRule) -> Option<Calibration> {
        if self.samples == 0 {
            return None;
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
            min_variance_scale: rule.min_variance_scale,
            confidence_z: rule.confidence_z,
            split: split.to_owned(),
            samples: self.samples,
            step_s,
            variance_scale,
            nll_before,
            nll_after,
        })
    }
}

impl Calibration {
    /// Applies the scale of step `k` to a Gaussian of that step.
    pub fn apply(&self, step: usize, g: Gaussian2) -> Gaussian2 {
        match self.variance_scale.get(step) {
            Some(&c) => g.with_variance_scaled(c),
            None => g,
        }
    }

    /// Checks the scales against a model's future: one per step, finite and positive, the
    /// same step length.
    pub fn check(&self, path: &Path, future_len: usize, step_s: f64) -> Result<(), ModelError> {
        let bad = |message: String| ModelError::Format {
            path: path.to_owned(),
            message,
        };
        if self.variance_scale.len() != future_len {
            return Err(bad(format!(
                "variance_scale has {} entries, the model predicts {future_len} steps",
                self.variance_scale.len()
            )));
        }
        if (self.step_s - step_s).abs() > 1e-9 {
            return Err(bad(format!(
                "step_s is {} s, the model's step is {step_s} s",
                self.step_s
            )));
        }
        if let Some((k, c)) = self
            .variance_scale
            .iter()
            .enumerate()
            .find(|(_, c)| !(c.is_finite() && **c > 0.0))
        {
            return Err(bad(format!(
                "variance_scale[{k}] = {c}: must be finite and > 0"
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
