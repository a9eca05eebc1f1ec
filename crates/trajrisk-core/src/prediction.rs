//! Probabilistic trajectory predictions: one bivariate Gaussian per future step.

use serde::{Deserialize, Serialize};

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
    /// One Gaussian per future step, the first at `t0 + step_s`.
    pub steps: Vec<Gaussian2>,
}

impl Prediction {
    /// Prediction horizon, s.
    pub fn horizon_s(&self) -> f64 {
        self.step_s * self.steps.len() as f64
    }

    /// The same prediction with every mean moved by `(dx_m, dy_m)`, e.g. from a target's frame
    /// at t0 to the road frame; spreads and correlations are unchanged.
    pub fn translated(&self, dx_m: f64, dy_m: f64) -> Self {
        Self {
            step_s: self.step_s,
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
        let p = Prediction {
            step_s: 0.2,
            steps: vec![Gaussian2 {
                mu_x_m: 1.0,
                mu_y_m: 2.0,
                sigma_x_m: 0.5,
                sigma_y_m: 0.1,
                rho: 0.3,
            }],
        };
        let q = p.translated(10.0, -1.0);
        assert_eq!(q.means_m(), vec![[11.0, 1.0]]);
        assert_eq!((q.steps[0].sigma_x_m, q.steps[0].rho), (0.5, 0.3));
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
    }
}
