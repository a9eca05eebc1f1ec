//! Probabilistic trajectory predictions: one bivariate law per future step, a Gaussian or a
//! Student t on the Gaussian's location and scale (see [`crate::law`]).

use serde::{Deserialize, Serialize};

use crate::law::Tail;

/// Bivariate Gaussian over a vehicle's position at one future step, in the road frame.
///
/// `sigma_*` are standard deviations (not their inverses), `rho` the correlation in (-1, 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gaussian2 {
    /// Mean longitudinal position, m.
    pub mu_x_m: f64,
    /// Mean lateral position, m.
    pub mu_y_m: f64,
    /// Longitudinal standard deviation, m (> 0).
    pub sigma_x_m: f64,
    /// Lateral standard deviation, m (> 0).
    pub sigma_y_m: f64,
    /// Correlation coefficient of x and y, in (-1, 1).
    pub rho: f64,
}

impl Gaussian2 {
    /// A point mass at `(x_m, y_m)`: zero spread is represented by tiny sigmas so that the
    /// density stays defined.
    pub fn point(x_m: f64, y_m: f64) -> Self {
        Self {
            mu_x_m: x_m,
            mu_y_m: y_m,
            sigma_x_m: 1e-3,
            sigma_y_m: 1e-3,
            rho: 0.0,
        }
    }

    /// Negative log-likelihood of the position `(x_m, y_m)` (natural log, position in metres).
    ///
    /// ```
    /// use trajrisk_core::Gaussian2;
    /// let g = Gaussian2 { mu_x_m: 0.0, mu_y_m: 0.0, sigma_x_m: 1.0, sigma_y_m: 1.0, rho: 0.0 };
    /// let nll = g.nll(0.0, 0.0);
    /// assert!((nll - (2.0 * std::f64::consts::PI).ln()).abs() < 1e-12);
    /// ```
    pub fn nll(&self, x_m: f64, y_m: f64) -> f64 {
        let dx = (x_m - self.mu_x_m) / self.sigma_x_m;
        let dy = (y_m - self.mu_y_m) / self.sigma_y_m;
        let one_minus_rho2 = 1.0 - self.rho * self.rho;
        let z = dx * dx + dy * dy - 2.0 * self.rho * dx * dy;
        (2.0 * std::f64::consts::PI).ln()
            + self.sigma_x_m.ln()
            + self.sigma_y_m.ln()
            + 0.5 * one_minus_rho2.ln()
            + z / (2.0 * one_minus_rho2)
    }

    /// Squared Mahalanobis distance of `(x_m, y_m)` from the mean, `d' Σ⁻¹ d`
    /// (dimensionless). The point lies inside the `n`-σ ellipse when it is `<= n²`; for a
    /// point drawn from this Gaussian it follows a χ² law with 2 degrees of freedom, so
    /// `P(d² <= n²) = 1 - exp(-n²/2)` (0.393 for 1 σ, 0.865 for 2 σ).
    ///
    /// ```
    /// use trajrisk_core::Gaussian2;
    /// let g = Gaussian2 { mu_x_m: 0.0, mu_y_m: 0.0, sigma_x_m: 2.0, sigma_y_m: 1.0, rho: 0.0 };
    /// assert!((g.mahalanobis_sq(2.0, 1.0) - 2.0).abs() < 1e-12);
    /// ```
    pub fn mahalanobis_sq(&self, x_m: f64, y_m: f64) -> f64 {
        let dx = (x_m - self.mu_x_m) / self.sigma_x_m;
        let dy = (y_m - self.mu_y_m) / self.sigma_y_m;
        (dx * dx + dy * dy - 2.0 * self.rho * dx * dy) / (1.0 - self.rho * self.rho)
    }

    /// The same Gaussian with its covariance multiplied by `variance_scale` (each sigma by
    /// its square root; the correlation and the mean unchanged).
    pub fn with_variance_scaled(&self, variance_scale: f64) -> Self {
        let s = variance_scale.sqrt();
        Self {
            sigma_x_m: self.sigma_x_m * s,
            sigma_y_m: self.sigma_y_m * s,
            ..*self
        }
    }

    /// The point `mu + L z` for a point `z` of the whitened plane (`L` the Cholesky factor of
    /// the scale matrix): how a draw of radius and direction becomes a position.
    pub fn at_whitened(&self, z: [f64; 2]) -> [f64; 2] {
        let cr = (1.0 - self.rho * self.rho).max(0.0).sqrt();
        [
            self.mu_x_m + self.sigma_x_m * z[0],
            self.mu_y_m + self.sigma_y_m * (self.rho * z[0] + cr * z[1]),
        ]
    }

    /// True when the parameters describe a proper distribution.
    pub fn is_valid(&self) -> bool {
        self.mu_x_m.is_finite()
            && self.mu_y_m.is_finite()
            && self.sigma_x_m.is_finite()
            && self.sigma_y_m.is_finite()
            && self.sigma_x_m > 0.0
            && self.sigma_y_m > 0.0
            && self.rho.is_finite()
            && self.rho.abs() < 1.0
    }
}

/// A predicted future trajectory of one vehicle: `steps[k]` is the position distribution at
/// `t0 + (k + 1) * step_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Time between consecutive steps, s.
    pub step_s: f64,
    /// One Gaussian per future step, the first at `t0 + step_s`: the law's location and scale.
    pub steps: Vec<Gaussian2>,
    /// Degrees of freedom of each step's Student t ([`Tail`]); empty when every step is the
    /// Gaussian itself (the paper's law). With a t, `steps`' sigmas are scales, not standard
    /// deviations.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dof: Vec<f64>,
}

impl Prediction {
    /// Prediction horizon, s.
    pub fn horizon_s(&self) -> f64 {
        self.step_s * self.steps.len() as f64
    }

    /// A Gaussian prediction (the paper's law).
    pub fn gaussian(step_s: f64, steps: Vec<Gaussian2>) -> Self {
        Self {
            step_s,
            steps,
            dof: Vec::new(),
        }
    }

    /// The tail of step `k`'s law.
    pub fn tail(&self, k: usize) -> Tail {
        Tail::from_dof(self.dof.get(k).copied())
    }

    /// The tails of every step.
    pub fn tails(&self) -> Vec<Tail> {
        (0..self.steps.len()).map(|k| self.tail(k)).collect()
    }

    /// True when every step is a proper law: valid Gaussians, and either no degrees of freedom
    /// or one valid value per step.
    pub fn is_valid(&self) -> bool {
        self.steps.iter().all(Gaussian2::is_valid)
            && (self.dof.is_empty()
                || (self.dof.len() == self.steps.len()
                    && (0..self.steps.len()).all(|k| self.tail(k).is_valid())))
    }

    /// How far (in the step's sigmas) the ellipse of the highest density holding `mass`
    /// reaches: 1 for a Gaussian at mass 0.393 (the 1-σ ellipse), more for a t.
    pub fn ellipse_radius(&self, k: usize, mass: f64) -> f64 {
        self.tail(k).radius_sq_for_mass(mass).sqrt()
    }

    /// One trajectory drawn from the prediction: every step's point at the same quantile of its
    /// law's radius (`P(d² > r_k) = survival`, in (0, 1]) and the same direction `angle_rad` in
    /// the whitened plane, `p_k = mu_k + L_k sqrt(r_k) (cos a, sin a)` (`L_k` the Cholesky factor
    /// of step k's scale matrix). With `survival` and `angle_rad` uniform, each step's point
    /// follows that step's law exactly (an elliptical law is its radius times a uniform
    /// direction); for a Gaussian this is the Box-Muller pair. One draw per trajectory keeps it
    /// as smooth as the mean and the spread: the errors of one vehicle are one wrong speed or
    /// one missed lane change, not per-step jitter. A t's survival is taken at least
    /// `f64::EPSILON` (its radius at `2^-1074` overflows; what is cut off has probability
    /// 2e-16), so every draw is finite.
    pub fn sample(&self, survival: f64, angle_rad: f64) -> Vec<[f64; 2]> {
        let (s, c) = angle_rad.sin_cos();
        self.steps
            .iter()
            .enumerate()
            .map(|(k, g)| {
                let tail = self.tail(k);
                let survival = match tail {
                    Tail::Gaussian => survival,
                    Tail::StudentT { .. } => survival.max(f64::EPSILON),
                };
                let radius = tail.radius_sq_for_survival(survival).sqrt();
                g.at_whitened([radius * c, radius * s])
            })
            .collect()
    }

    /// The same prediction with every mean moved by `(dx_m, dy_m)`, e.g. from a target's frame
    /// at t0 to the road frame; spreads and correlations are unchanged.
    pub fn translated(&self, dx_m: f64, dy_m: f64) -> Self {
        Self {
            step_s: self.step_s,
            dof: self.dof.clone(),
            steps: self
                .steps
                .iter()
                .map(|g| Gaussian2 {
                    mu_x_m: g.mu_x_m + dx_m,
                    mu_y_m: g.mu_y_m + dy_m,
                    ..*g
                })
                .collect(),
        }
    }

    /// The predicted mean positions `[x_m, y_m]`, one per step.
    pub fn means_m(&self) -> Vec<[f64; 2]> {
        self.steps.iter().map(|g| [g.mu_x_m, g.mu_y_m]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nll_matches_closed_form_for_correlated_gaussian() {
        let g = Gaussian2 {
            mu_x_m: 1.0,
            mu_y_m: -2.0,
            sigma_x_m: 2.0,
            sigma_y_m: 0.5,
            rho: 0.3,
        };
        // Density from the covariance matrix directly.
        let (sx, sy, r) = (2.0f64, 0.5f64, 0.3f64);
        let det = sx * sx * sy * sy * (1.0 - r * r);
        let inv = [
            [sy * sy / det, -r * sx * sy / det],
            [-r * sx * sy / det, sx * sx / det],
        ];
        let d = [2.5 - 1.0, -1.0 + 2.0];
        let q = d[0] * (inv[0][0] * d[0] + inv[0][1] * d[1])
            + d[1] * (inv[1][0] * d[0] + inv[1][1] * d[1]);
        let expected = (2.0 * std::f64::consts::PI).ln() + 0.5 * det.ln() + 0.5 * q;
        assert!((g.nll(2.5, -1.0) - expected).abs() < 1e-12);
    }

    #[test]
    fn translation_moves_means_only() {
        let mut p = Prediction::gaussian(
            0.2,
            vec![Gaussian2 {
                mu_x_m: 1.0,
                mu_y_m: 2.0,
                sigma_x_m: 0.5,
                sigma_y_m: 0.1,
                rho: 0.3,
            }],
        );
        p.dof = vec![2.5];
        let q = p.translated(10.0, -1.0);
        assert_eq!(q.means_m(), vec![[11.0, 1.0]]);
        assert_eq!((q.steps[0].sigma_x_m, q.steps[0].rho), (0.5, 0.3));
        assert_eq!(q.tail(0), Tail::StudentT { dof: 2.5 });
    }

    use crate::test_rng::Normals;

    fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * q) as usize]
    }

    #[test]
    fn draws_follow_the_student_t_definition() {
        // Oracle: the t's definition, a Gaussian divided by sqrt(chi²_3 / 3) built from three
        // more normals, against the radius-and-direction draws of `sample`.
        let g = Gaussian2 {
            mu_x_m: 3.0,
            mu_y_m: -1.0,
            sigma_x_m: 2.0,
            sigma_y_m: 0.5,
            rho: -0.6,
        };
        let mut p = Prediction::gaussian(0.2, vec![g]);
        p.dof = vec![3.0];
        let mut normals = Normals(7);
        let n = 100_000;
        let mut normal = || normals.pair().0;
        let (mut by_def_x, mut by_def_y) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let (z0, z1) = (normal(), normal());
            let w = (normal().powi(2) + normal().powi(2) + normal().powi(2)) / 3.0;
            let c = (1.0 - g.rho * g.rho).sqrt();
            by_def_x.push(g.sigma_x_m * z0 / w.sqrt());
            by_def_y.push(g.sigma_y_m * (g.rho * z0 + c * z1) / w.sqrt());
        }
        let mut uniforms = Normals(11);
        let mut v = || uniforms.uniform();
        let (mut drawn_x, mut drawn_y) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let d = p.sample(v(), 2.0 * std::f64::consts::PI * v());
            drawn_x.push(d[0][0] - g.mu_x_m);
            drawn_y.push(d[0][1] - g.mu_y_m);
        }
        for q in [0.05, 0.25, 0.5, 0.75, 0.95, 0.99] {
            for (a, b, sigma) in [
                (&by_def_x, &drawn_x, g.sigma_x_m),
                (&by_def_y, &drawn_y, g.sigma_y_m),
            ] {
                let (qa, qb) = (quantile(a.clone(), q), quantile(b.clone(), q));
                assert!((qa - qb).abs() < 0.04 * sigma, "q {q}: {qa} vs {qb}");
            }
        }
    }

    #[test]
    fn gaussian_draws_are_box_muller_and_smooth() {
        let steps: Vec<Gaussian2> = (1..=5)
            .map(|k| Gaussian2 {
                mu_x_m: 6.0 * k as f64,
                mu_y_m: 2.0,
                sigma_x_m: 0.1 * k as f64,
                sigma_y_m: 0.02 * k as f64,
                rho: 0.5,
            })
            .collect();
        let p = Prediction::gaussian(0.2, steps.clone());
        let (u1, u2) = (0.3f64, 0.8f64);
        let (r, a) = ((-2.0 * u1.ln()).sqrt(), 2.0 * std::f64::consts::PI * u2);
        let d = p.sample(u1, a);
        for (g, q) in steps.iter().zip(&d) {
            let c = (1.0 - g.rho * g.rho).sqrt();
            let want = [
                g.mu_x_m + g.sigma_x_m * r * a.cos(),
                g.mu_y_m + g.sigma_y_m * (g.rho * r * a.cos() + c * r * a.sin()),
            ];
            assert!((q[0] - want[0]).abs() < 1e-12 && (q[1] - want[1]).abs() < 1e-12);
        }
        // Sigmas linear in k and the same draw at every step: second differences vanish, for
        // a Student t with the same dof at every step too.
        for k in 1..4 {
            assert!((d[k + 1][0] - 2.0 * d[k][0] + d[k - 1][0]).abs() < 1e-9);
        }
        let mut t = p.clone();
        t.dof = vec![2.0; 5];
        let d = t.sample(0.2, 2.1);
        for k in 1..4 {
            let dd = d[k + 1][0] - 2.0 * d[k][0] + d[k - 1][0];
            assert!(dd.abs() < 1e-9, "{k}: {dd}");
        }
    }

    #[test]
    fn a_gaussian_s_ellipse_of_the_1_sigma_mass_is_its_1_sigma_ellipse() {
        let mut p = Prediction::gaussian(0.2, vec![Gaussian2::point(0.0, 0.0); 2]);
        let one_sigma = crate::metrics::CALIBRATED_COVERAGE_1SIGMA;
        assert_eq!(p.ellipse_radius(0, one_sigma), 1.0);
        p.dof = vec![2.0, 2.0];
        // A t of 2 dof: d² <= r holds r / (2 + r), so mass 0.393 needs r = 2 p / (1 - p).
        let r = 2.0 * one_sigma / (1.0 - one_sigma);
        assert!((p.ellipse_radius(1, one_sigma) - r.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_farthest_draws_are_finite() {
        let mut p = Prediction::gaussian(0.2, vec![Gaussian2::point(0.0, 0.0); 2]);
        p.dof = vec![1.0, 1.3];
        for survival in [f64::MIN_POSITIVE, 1e-300, f64::EPSILON, 1.0] {
            let d = p.sample(survival, 0.3);
            assert!(
                d.iter().flatten().all(|v| v.is_finite()),
                "{survival}: {d:?}"
            );
        }
        p.dof.clear();
        assert!(
            p.sample(f64::MIN_POSITIVE, 0.3)
                .iter()
                .flatten()
                .all(|v| v.is_finite())
        );
    }

    #[test]
    fn validity_rejects_degenerate_parameters() {
        let mut g = Gaussian2::point(0.0, 0.0);
        assert!(g.is_valid());
        g.rho = 1.0;
        assert!(!g.is_valid());
        g.rho = 0.0;
        g.sigma_x_m = 0.0;
        assert!(!g.is_valid());
        let mut p = Prediction::gaussian(0.2, vec![Gaussian2::point(0.0, 0.0); 2]);
        assert!(p.is_valid());
        p.dof = vec![2.0];
        assert!(!p.is_valid(), "one dof for two steps");
        p.dof = vec![2.0, 0.5];
        assert!(!p.is_valid(), "a t without a mean");
        p.dof = vec![2.0, f64::INFINITY];
        assert!(p.is_valid(), "an infinite dof is the Gaussian");
    }
}
