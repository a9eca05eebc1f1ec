//! The metrics every evaluator shares: RMSE per horizon, ADE, FDE and NLL per horizon.
//!
//! RMSE at horizon `h` is `sqrt(mean over samples of (dx² + dy²))` at the step `h / step_s`,
//! in metres, as in the CS-LSTM literature. ADE is the mean Euclidean error over all future steps
//! and samples, FDE the mean Euclidean error at the last step.
//!
//! Coverage at horizon `h` (only for probabilistic predictions) is the fraction of samples whose
//! true position at `h` lies inside the predicted 1-σ (2-σ) ellipse: for a Gaussian, squared
//! Mahalanobis distance `<= 1` (`<= 4`); for a Student t ([`crate::law`]), inside its
//! highest-density ellipse of the same mass. For a calibrated law it is
//! [`CALIBRATED_COVERAGE_1SIGMA`] (0.393) and [`CALIBRATED_COVERAGE_2SIGMA`] (0.865); higher
//! means the spread is too wide, lower too narrow. The NLL is that of the law scored.

use serde::{Deserialize, Serialize};

use crate::law::Tail;
use crate::prediction::Gaussian2;

/// Probability mass of a bivariate Gaussian inside its 1-σ ellipse, `1 - exp(-1/2)`.
pub const CALIBRATED_COVERAGE_1SIGMA: f64 = 0.393_469_340_287_366_6;
/// Probability mass of a bivariate Gaussian inside its 2-σ ellipse, `1 - exp(-2)`.
pub const CALIBRATED_COVERAGE_2SIGMA: f64 = 0.864_664_716_763_387_3;

/// Errors from feeding the accumulator inconsistent samples.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// A sample does not have the number of steps the accumulator was built for.
    #[error("sample has {got} future steps, expected {expected}")]
    StepCount { expected: usize, got: usize },
    /// A horizon is not a whole number of steps within the predicted future.
    #[error(
        "horizon {horizon_s} s is not a whole number of {step_s} s steps within {n_steps} steps"
    )]
    Horizon {
        horizon_s: f64,
        step_s: f64,
        n_steps: usize,
    },
}

/// Final metrics of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HorizonMetrics {
    /// Number of samples scored.
    pub samples: usize,
    /// The horizons the per-horizon figures refer to, s.
    pub horizons_s: Vec<f64>,
    /// RMSE at each horizon, m.
    pub rmse_m: Vec<f64>,
    /// Mean NLL of the scored law at each horizon (only when laws were scored).
    pub nll: Option<Vec<f64>>,
    /// Fraction of samples whose true position lies within the predicted 1-σ ellipse
    /// (squared Mahalanobis distance <= 1 for a Gaussian; for a Student t its highest-density
    /// ellipse of the same mass, 0.393), at each horizon (only when laws were scored).
    #[serde(default)]
    pub coverage_1sigma: Option<Vec<f64>>,
    /// The same within the 2-σ ellipse (squared Mahalanobis distance <= 4; mass 0.865).
    #[serde(default)]
    pub coverage_2sigma: Option<Vec<f64>>,
    /// Per axis of the OV frame (x along the OV's heading at t0, y to its left): the fraction
    /// of samples whose error on that axis alone is within its sigma, `|error_x| <= sigma_x`
    /// (for a Student t, within the central interval of its x marginal holding 0.683; 0.683
    /// when calibrated). Tells which axis a 2-D coverage off 0.393 comes from.
    #[serde(default)]
    pub coverage_1sigma_x: Option<Vec<f64>>,
    /// The same for y, `|error_y| <= sigma_y`.
    #[serde(default)]
    pub coverage_1sigma_y: Option<Vec<f64>>,
    /// Average displacement error over all steps, m.
    pub ade_m: f64,
    /// Final displacement error (last step), m.
    pub fde_m: f64,
    /// For a prediction of several modes: minimum ADE/FDE over the modes, miss rate, manoeuvre
    /// accuracy, Brier score (flattened into the same object). The other figures are then the
    /// field's: RMSE, ADE and FDE of the most probable mode, NLL and coverage of the mixture
    /// (coverage: the truth within the mixture's highest-density region of mass 0.393 /
    /// 0.865, estimated by draws), no per-axis coverage.
    #[serde(default, flatten, skip_serializing_if = "Option::is_none")]
    pub modes: Option<crate::mixture::ModeMetrics>,
}

/// Accumulates squared errors per future step; mergeable, so that shards can be scored in
/// parallel and combined.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsAccumulator {
    horizons_s: Vec<f64>,
    horizon_steps: Vec<usize>,
    n_steps: usize,
    samples: usize,
    sum_sq_m2: Vec<f64>,
    sum_dist_m: f64,
    sum_final_m: f64,
    nll_sum: Vec<f64>,
    nll_samples: usize,
    /// Samples within the 1-σ / 2-σ ellipse, per step.
    within_1sigma: Vec<usize>,
    within_2sigma: Vec<usize>,
    /// Samples with `|error| <= sigma` on x / on y alone, per step.
    within_1sigma_x: Vec<usize>,
    within_1sigma_y: Vec<usize>,
    /// Per step, the last tail scored and its per-axis 1-σ half-width (a t's takes a root
    /// search; the tails of a model's steps do not change between samples).
    axis_one_sigma: Vec<Option<(Tail, f64)>>,
}

impl MetricsAccumulator {
    /// An accumulator for futures of `n_steps` steps of `step_s` seconds, reporting at
    /// `horizons_s` (each a whole number of steps).
    pub fn new(step_s: f64, n_steps: usize, horizons_s: &[f64]) -> Result<Self, MetricsError> {
        let mut horizon_steps = Vec::with_capacity(horizons_s.len());
        for &h in horizons_s {
            let k = (h / step_s).round();
            if k < 1.0 || k as usize > n_steps || (k * step_s - h).abs() > 1e-6 {
                return Err(MetricsError::Horizon {
                    horizon_s: h,
                    step_s,
                    n_steps,
                });
            }
            horizon_steps.push(k as usize - 1);
        }
        Ok(Self {
            horizons_s: horizons_s.to_vec(),
            horizon_steps,
            n_steps,
            samples: 0,
            sum_sq_m2: vec![0.0; n_steps],
            sum_dist_m: 0.0,
            sum_final_m: 0.0,
            nll_sum: vec![0.0; n_steps],
            nll_samples: 0,
            within_1sigma: vec![0; n_steps],
            within_2sigma: vec![0; n_steps],
            within_1sigma_x: vec![0; n_steps],
            within_1sigma_y: vec![0; n_steps],
            axis_one_sigma: vec![None; n_steps],
        })
    }

    /// The paper's protocol: 25 steps of 0.2 s, reported at 1, 2, 3, 4 and 5 s.
    pub fn paper() -> Self {
        Self {
            horizons_s: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            horizon_steps: vec![4, 9, 14, 19, 24],
            n_steps: 25,
            samples: 0,
            sum_sq_m2: vec![0.0; 25],
            sum_dist_m: 0.0,
            sum_final_m: 0.0,
            nll_sum: vec![0.0; 25],
            nll_samples: 0,
            within_1sigma: vec![0; 25],
            within_2sigma: vec![0; 25],
            within_1sigma_x: vec![0; 25],
            within_1sigma_y: vec![0; 25],
            axis_one_sigma: vec![None; 25],
        }
    }

    /// Adds one sample: predicted and true positions per future step, m.
    pub fn add(&mut self, pred_m: &[[f64; 2]], truth_m: &[[f64; 2]]) -> Result<(), MetricsError> {
        self.check_len(pred_m.len())?;
        self.check_len(truth_m.len())?;
        self.add_errors(
            pred_m
                .iter()
                .zip(truth_m)
                .map(|(p, t)| (p[0] - t[0], p[1] - t[1])),
        );
        Ok(())
    }

    /// Adds one sample scored by its Gaussians: the means give the position errors, the
    /// densities the NLL, the ellipses the coverage.
    pub fn add_gaussian(
        &mut self,
        pred: &[Gaussian2],
        truth_m: &[[f64; 2]],
    ) -> Result<(), MetricsError> {
        self.add_law(pred, &[], truth_m)
    }

    /// Adds one sample scored by its laws: step k's location and scale `pred[k]`, its tail
    /// `tails[k]` (an empty `tails`: every step Gaussian). The means give the position errors,
    /// the densities the NLL, the highest-density ellipses of mass 0.393 and 0.865 the
    /// coverage, the central interval of each axis's marginal holding 0.683 the per-axis
    /// coverage.
    pub fn add_law(
        &mut self,
        pred: &[Gaussian2],
        tails: &[Tail],
        truth_m: &[[f64; 2]],
    ) -> Result<(), MetricsError> {
        self.check_len(pred.len())?;
        self.check_len(truth_m.len())?;
        if !tails.is_empty() {
            self.check_len(tails.len())?;
        }
        self.add_errors(
            pred.iter()
                .zip(truth_m)
                .map(|(g, t)| (g.mu_x_m - t[0], g.mu_y_m - t[1])),
        );
        for (k, (g, t)) in pred.iter().zip(truth_m).enumerate() {
            let tail = tails.get(k).copied().unwrap_or(Tail::Gaussian);
            self.nll_sum[k] += tail.nll(g, t[0], t[1]);
            let d2 = g.mahalanobis_sq(t[0], t[1]);
            let (r1, r2, q) = match tail {
                Tail::Gaussian => (1.0, 4.0, 1.0),
                _ => {
                    let q = match self.axis_one_sigma[k] {
                        Some((cached, q)) if cached == tail => q,
                        _ => {
                            let q = tail.axis_one_sigma();
                            self.axis_one_sigma[k] = Some((tail, q));
                            q
                        }
                    };
                    (
                        tail.radius_sq_for_mass(CALIBRATED_COVERAGE_1SIGMA),
                        tail.radius_sq_for_mass(CALIBRATED_COVERAGE_2SIGMA),
                        q,
                    )
                }
            };
            self.within_1sigma[k] += usize::from(d2 <= r1);
            self.within_2sigma[k] += usize::from(d2 <= r2);
            self.within_1sigma_x[k] += usize::from((t[0] - g.mu_x_m).abs() <= q * g.sigma_x_m);
            self.within_1sigma_y[k] += usize::from((t[1] - g.mu_y_m).abs() <= q * g.sigma_y_m);
        }
        self.nll_samples += 1;
        Ok(())
    }

    /// Combines the sums of another accumulator built with the same protocol.
    pub fn merge(&mut self, other: &Self) {
        debug_assert_eq!(self.horizon_steps, other.horizon_steps);
        debug_assert_eq!(self.n_steps, other.n_steps);
        self.samples += other.samples;
        for (a, b) in self.sum_sq_m2.iter_mut().zip(&other.sum_sq_m2) {
            *a += b;
        }
        self.sum_dist_m += other.sum_dist_m;
        self.sum_final_m += other.sum_final_m;
        for (a, b) in self.nll_sum.iter_mut().zip(&other.nll_sum) {
            *a += b;
        }
        self.nll_samples += other.nll_samples;
        for (a, b) in self.within_1sigma.iter_mut().zip(&other.within_1sigma) {
            *a += b;
        }
        for (mine, theirs) in [
            (&mut self.within_2sigma, &other.within_2sigma),
            (&mut self.within_1sigma_x, &other.within_1sigma_x),
            (&mut self.within_1sigma_y, &other.within_1sigma_y),
        ] {
            for (a, b) in mine.iter_mut().zip(theirs) {
                *a += b;
            }
        }
    }

    /// Number of samples added so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The metrics over everything added so far (zeros when nothing was added).
    pub fn finish(&self) -> HorizonMetrics {
        let n = self.samples.max(1) as f64;
        let rmse_m = self
            .horizon_steps
            .iter()
            .map(|&k| (self.sum_sq_m2[k] / n).sqrt())
            .collect();
        let gaussians = self.nll_samples > 0 && self.nll_samples == self.samples;
        let per_horizon = |sums: &[f64]| -> Option<Vec<f64>> {
            gaussians.then(|| {
                self.horizon_steps
                    .iter()
                    .map(|&k| sums[k] / self.nll_samples as f64)
                    .collect()
            })
        };
        let as_f64 = |counts: &[usize]| counts.iter().map(|&c| c as f64).collect::<Vec<_>>();
        HorizonMetrics {
            samples: self.samples,
            horizons_s: self.horizons_s.clone(),
            rmse_m,
            nll: per_horizon(&self.nll_sum),
            coverage_1sigma: per_horizon(&as_f64(&self.within_1sigma)),
            coverage_2sigma: per_horizon(&as_f64(&self.within_2sigma)),
            coverage_1sigma_x: per_horizon(&as_f64(&self.within_1sigma_x)),
            coverage_1sigma_y: per_horizon(&as_f64(&self.within_1sigma_y)),
            ade_m: self.sum_dist_m / (n * self.n_steps as f64),
            fde_m: self.sum_final_m / n,
            modes: None,
        }
    }

    fn check_len(&self, got: usize) -> Result<(), MetricsError> {
        if got == self.n_steps {
            Ok(())
        } else {
            Err(MetricsError::StepCount {
                expected: self.n_steps,
                got,
            })
        }
    }

    fn add_errors(&mut self, errors_m: impl Iterator<Item = (f64, f64)>) {
        let mut last = 0.0;
        for (k, (dx, dy)) in errors_m.enumerate() {
            let sq = dx * dx + dy * dy;
            self.sum_sq_m2[k] += sq;
            last = sq.sqrt();
            self.sum_dist_m += last;
        }
        self.sum_final_m += last;
        self.samples += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(offset_m: f64) -> Vec<[f64; 2]> {
        (0..25).map(|k| [k as f64 + offset_m, 0.0]).collect()
    }

    #[test]
    fn perfect_prediction_scores_zero() {
        let mut acc = MetricsAccumulator::paper();
        acc.add(&line(0.0), &line(0.0)).unwrap();
        let m = acc.finish();
        assert_eq!(m.samples, 1);
        assert!(m.rmse_m.iter().all(|&r| r == 0.0));
        assert_eq!(m.ade_m, 0.0);
        assert_eq!(m.fde_m, 0.0);
        assert!(m.nll.is_none());
        assert!(m.coverage_1sigma.is_none() && m.coverage_2sigma.is_none());
    }

    #[test]
    fn rmse_is_root_mean_of_squared_distances() {
        let mut acc = MetricsAccumulator::paper();
        acc.add(&line(3.0), &line(0.0)).unwrap();
        acc.add(&line(4.0), &line(0.0)).unwrap();
        let m = acc.finish();
        let expected = ((9.0 + 16.0) / 2.0f64).sqrt();
        for r in &m.rmse_m {
            assert!((r - expected).abs() < 1e-12);
        }
        assert!((m.ade_m - 3.5).abs() < 1e-12);
        assert!((m.fde_m - 3.5).abs() < 1e-12);
    }

    #[test]
    fn merge_equals_sequential() {
        let mut a = MetricsAccumulator::paper();
        let mut b = MetricsAccumulator::paper();
        let mut all = MetricsAccumulator::paper();
        a.add(&line(1.0), &line(0.0)).unwrap();
        b.add(&line(-2.0), &line(0.5)).unwrap();
        all.add(&line(1.0), &line(0.0)).unwrap();
        all.add(&line(-2.0), &line(0.5)).unwrap();
        a.merge(&b);
        assert_eq!(a.finish(), all.finish());
    }

    #[test]
    fn wrong_step_count_is_an_error() {
        let mut acc = MetricsAccumulator::paper();
        let short = vec![[0.0, 0.0]; 24];
        assert_eq!(
            acc.add(&short, &line(0.0)),
            Err(MetricsError::StepCount {
                expected: 25,
                got: 24
            })
        );
    }

    #[test]
    fn custom_horizons_map_to_steps() {
        let acc = MetricsAccumulator::new(0.2, 25, &[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(acc, MetricsAccumulator::paper());
        assert!(MetricsAccumulator::new(0.2, 25, &[5.2]).is_err());
        assert!(MetricsAccumulator::new(0.2, 25, &[0.5]).is_err());
    }

    #[test]
    fn nll_reported_when_every_sample_has_gaussians() {
        let mut acc = MetricsAccumulator::paper();
        let pred: Vec<Gaussian2> = line(0.0)
            .iter()
            .map(|p| Gaussian2 {
                mu_x_m: p[0],
                mu_y_m: p[1],
                sigma_x_m: 1.0,
                sigma_y_m: 1.0,
                rho: 0.0,
            })
            .collect();
        acc.add_gaussian(&pred, &line(0.0)).unwrap();
        let nll = acc.finish().nll.unwrap();
        let expected = (2.0 * std::f64::consts::PI).ln();
        assert!(nll.iter().all(|v| (v - expected).abs() < 1e-12));
    }

    use crate::test_rng::Normals;

    /// Scores `n` samples whose truth at every step is drawn from `truth_g` (a correlated
    /// Gaussian, via the Cholesky factor of its covariance) while `pred_g` is predicted.
    fn coverage_of(truth_g: Gaussian2, pred_g: Gaussian2, n: usize) -> HorizonMetrics {
        let mut normals = Normals(7);
        let mut acc = MetricsAccumulator::paper();
        let pred = vec![pred_g; 25];
        let (sx, sy, r) = (truth_g.sigma_x_m, truth_g.sigma_y_m, truth_g.rho);
        for _ in 0..n {
            let truth: Vec<[f64; 2]> = (0..25)
                .map(|_| {
                    let (a, b) = normals.pair();
                    [
                        truth_g.mu_x_m + sx * a,
                        truth_g.mu_y_m + sy * (r * a + (1.0 - r * r).sqrt() * b),
                    ]
                })
                .collect();
            acc.add_gaussian(&pred, &truth).unwrap();
        }
        acc.finish()
    }

    #[test]
    fn coverage_of_a_calibrated_gaussian_matches_the_chi_square_law() {
        let g = Gaussian2 {
            mu_x_m: 3.0,
            mu_y_m: -1.0,
            sigma_x_m: 2.0,
            sigma_y_m: 0.4,
            rho: 0.7,
        };
        let n = 20_000;
        let m = coverage_of(g, g, n);
        // Binomial standard deviations at n = 20000: 0.0035 and 0.0024; allow about 3.5 of them.
        for c in m.coverage_1sigma.unwrap() {
            assert!((c - CALIBRATED_COVERAGE_1SIGMA).abs() < 0.012, "{c}");
        }
        for c in m.coverage_2sigma.unwrap() {
            assert!((c - CALIBRATED_COVERAGE_2SIGMA).abs() < 0.009, "{c}");
        }
        assert!((CALIBRATED_COVERAGE_1SIGMA - (1.0 - (-0.5f64).exp())).abs() < 1e-15);
        assert!((CALIBRATED_COVERAGE_2SIGMA - (1.0 - (-2.0f64).exp())).abs() < 1e-15);
    }

    #[test]
    fn a_student_t_scored_as_itself_is_calibrated_and_as_a_gaussian_is_not() {
        // Truth by the t's definition: a correlated Gaussian divided by sqrt(chi²_3 / 3), the
        // chi-square from three more normals. Scored with the t law of the same location and
        // scale: coverage at the Gaussian's nominal masses on the plane and on each axis.
        let g = Gaussian2 {
            mu_x_m: 1.0,
            mu_y_m: 0.5,
            sigma_x_m: 1.5,
            sigma_y_m: 0.3,
            rho: -0.4,
        };
        let mut normals = Normals(3);
        let tails = vec![Tail::StudentT { dof: 3.0 }; 25];
        let pred = vec![g; 25];
        let (mut as_t, mut as_gaussian) =
            (MetricsAccumulator::paper(), MetricsAccumulator::paper());
        for _ in 0..20_000 {
            let truth: Vec<[f64; 2]> = (0..25)
                .map(|_| {
                    let (a, b) = normals.pair();
                    let (c, d) = normals.pair();
                    let (e, _) = normals.pair();
                    let w = ((c * c + d * d + e * e) / 3.0).sqrt();
                    let r = g.rho;
                    [
                        g.mu_x_m + g.sigma_x_m * a / w,
                        g.mu_y_m + g.sigma_y_m * (r * a + (1.0 - r * r).sqrt() * b) / w,
                    ]
                })
                .collect();
            as_t.add_law(&pred, &tails, &truth).unwrap();
            as_gaussian.add_gaussian(&pred, &truth).unwrap();
        }
        let (t, n) = (as_t.finish(), as_gaussian.finish());
        for k in 0..5 {
            let c1 = t.coverage_1sigma.as_ref().unwrap()[k];
            let c2 = t.coverage_2sigma.as_ref().unwrap()[k];
            assert!((c1 - CALIBRATED_COVERAGE_1SIGMA).abs() < 0.012, "{c1}");
            assert!((c2 - CALIBRATED_COVERAGE_2SIGMA).abs() < 0.009, "{c2}");
            for axis in [&t.coverage_1sigma_x, &t.coverage_1sigma_y] {
                let c = axis.as_ref().unwrap()[k];
                assert!((c - 0.6827).abs() < 0.012, "{c}");
            }
            // The Gaussian of the same scale puts too little inside its 2-sigma ellipse and
            // explains the data worse.
            assert!(n.coverage_2sigma.as_ref().unwrap()[k] < c2 - 0.03);
            assert!(n.nll.as_ref().unwrap()[k] > t.nll.as_ref().unwrap()[k] + 0.05);
        }
    }

    #[test]
    fn per_axis_coverage_tells_which_sigma_is_off() {
        // The truth's marginal on each axis is normal, so |error| <= sigma has probability
        // erf(1 / sqrt 2) = 0.6827 on an axis whose sigma is right, and erf(3 / sqrt 2) =
        // 0.9973 on one whose sigma is three times too wide.
        let truth = Gaussian2 {
            mu_x_m: 1.0,
            mu_y_m: 0.5,
            sigma_x_m: 1.5,
            sigma_y_m: 0.2,
            rho: 0.3,
        };
        let wide_y = Gaussian2 {
            sigma_y_m: 0.6,
            ..truth
        };
        let m = coverage_of(truth, wide_y, 20_000);
        // Binomial standard deviations at n = 20000: 0.0033 and 0.0004.
        for c in m.coverage_1sigma_x.unwrap() {
            assert!((c - 0.6827).abs() < 0.012, "{c}");
        }
        for c in m.coverage_1sigma_y.unwrap() {
            assert!((c - 0.9973).abs() < 0.002, "{c}");
        }
        // Without Gaussians there is no coverage.
        let mut acc = MetricsAccumulator::paper();
        acc.add(&[[0.0; 2]; 25], &[[1.0, 0.0]; 25]).unwrap();
        let m = acc.finish();
        assert!(m.coverage_1sigma_x.is_none() && m.coverage_1sigma_y.is_none());
    }

    #[test]
    fn coverage_of_too_narrow_and_too_wide_sigmas() {
        let truth = Gaussian2 {
            mu_x_m: 0.0,
            mu_y_m: 0.0,
            sigma_x_m: 1.0,
            sigma_y_m: 3.0,
            rho: -0.4,
        };
        // Predicting half the true sigmas: inside the predicted 1-σ (2-σ) ellipse means inside
        // the true 0.5-σ (1-σ) one, probability 1 - exp(-1/8) (1 - exp(-1/2)).
        let narrow = coverage_of(truth, truth.with_variance_scaled(0.25), 20_000);
        let c1 = narrow.coverage_1sigma.unwrap();
        let c2 = narrow.coverage_2sigma.unwrap();
        assert!((c1[4] - (1.0 - (-0.125f64).exp())).abs() < 0.01, "{c1:?}");
        assert!((c2[4] - CALIBRATED_COVERAGE_1SIGMA).abs() < 0.012, "{c2:?}");
        // Twice the true sigmas: inside the true 2-σ (4-σ) ellipse.
        let wide = coverage_of(truth, truth.with_variance_scaled(4.0), 20_000);
        let c1 = wide.coverage_1sigma.unwrap();
        let c2 = wide.coverage_2sigma.unwrap();
        assert!((c1[0] - CALIBRATED_COVERAGE_2SIGMA).abs() < 0.009, "{c1:?}");
        assert!((c2[0] - (1.0 - (-8.0f64).exp())).abs() < 0.002, "{c2:?}");
    }

    #[test]
    fn coverage_merges_like_the_other_sums() {
        let g = Gaussian2 {
            mu_x_m: 0.0,
            mu_y_m: 0.0,
            sigma_x_m: 1.0,
            sigma_y_m: 1.0,
            rho: 0.0,
        };
        let inside = vec![[0.5, 0.5]; 25]; // d² = 0.5
        let between = vec![[1.5, 0.0]; 25]; // d² = 2.25
        let outside = vec![[3.0, 0.0]; 25]; // d² = 9
        let pred = vec![g; 25];
        let (mut a, mut b) = (MetricsAccumulator::paper(), MetricsAccumulator::paper());
        a.add_gaussian(&pred, &inside).unwrap();
        b.add_gaussian(&pred, &between).unwrap();
        b.add_gaussian(&pred, &outside).unwrap();
        a.merge(&b);
        let m = a.finish();
        assert!(
            m.coverage_1sigma
                .unwrap()
                .iter()
                .all(|c| (c - 1.0 / 3.0).abs() < 1e-12)
        );
        assert!(
            m.coverage_2sigma
                .unwrap()
                .iter()
                .all(|c| (c - 2.0 / 3.0).abs() < 1e-12)
        );
    }
}
