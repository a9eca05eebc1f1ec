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
//! The t needs windows: the 0.865 quantile of `n` values is uncertain by about
//! `sqrt(0.865 * 0.135 / n)` in mass (0.038 for the real-US101 model's 81 validation windows),
//! and its degrees of freedom, a property of the tail, are less certain still. With fewer
//! than [`MIN_COVERAGE_WINDOWS`] (500: 0.015) the default law falls back to the Gaussian's
//! maximum-likelihood scale per step (`confidence_z` 0, no lower bound), and `method` says so.
//! Measured on real US-101 by file group (each file scored by a model fine-tuned without it,
//! validated on one other file of 20 or 81 windows; 557 windows): the t fitted by maximum
//! likelihood on those few windows held 0.20-0.29 of the never-seen windows in its 1-σ
//! ellipse at 1-5 s and 0.70-0.85 in its 2-σ one (too narrow in the core, too heavy in the
//! tail: some fits had 1-3 degrees of freedom), NLL at 5 s 4.67; the Gaussian's scales held
//! 0.35-0.42 and 0.69-0.87, NLL at 5 s 4.65 (0.1-0.2 nats worse at 1-2 s, as good or better
//! from 3 s), and the decisions replayed on those files touched fewer vehicles (docs/replay.md).
//! `"student_t_max_likelihood"` fits `c` and `ν` by maximum likelihood always: the t's NLL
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

mod fit;
pub use fit::CalibrationFit;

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
    /// `confidence_z`; with a note when the t had too few windows), `"student_t_coverage"` or
    /// `"student_t_max_likelihood"` (a t's scale and degrees of freedom; see the module
    /// documentation).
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

/// Fewest windows the Student t's fit rests on; with fewer the default law is the Gaussian's
/// maximum-likelihood scale per step (see the module documentation).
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
mod tests;
