//! The law of one predicted step: the network's bivariate Gaussian, or a bivariate Student t on
//! the same location and scale matrix.
//!
//! Both are elliptical: with `d²` the squared Mahalanobis distance of a point from the mean
//! under the step's scale matrix `Σ` (the [`Gaussian2`]'s `sigma_x`, `sigma_y`, `rho`), the
//! density depends on the point only through `d²`, and the probability mass inside the
//! ellipse `d² <= r` has a closed form:
//!
//! | law | density | `P(d² <= r)` |
//! |---|---|---|
//! | Gaussian | `exp(-d²/2) / (2π sqrt|Σ|)` | `1 - exp(-r/2)` |
//! | Student t, `ν` degrees of freedom | `(1 + d²/ν)^(-(ν/2 + 1)) / (2π sqrt|Σ|)` | `1 - (1 + r/ν)^(-ν/2)` |
//!
//! (the bivariate t's normalising constant `Γ(ν/2 + 1) / (Γ(ν/2) ν π)` is `1/(2π)` times one,
//! so no gamma function is needed). The t is a Gaussian whose scale matrix is divided by an
//! independent `χ²_ν / ν` draw: heavier tails for the same centre, the Gaussian as `ν -> ∞`.
//! For `ν <= 2` it has no finite covariance, so its `sigma`s are scales, not standard
//! deviations; the ellipses that mean what the 1-σ and 2-σ ellipses of a Gaussian mean are its
//! highest-density regions of the same mass, 0.393 and 0.865 ([`Tail::radius_sq_for_mass`]).
//! Why a t at all: the prediction errors of highway traffic are heavy-tailed (the model's
//! README measures it), and no Gaussian can put 39 % of the windows within its 1-σ ellipse
//! and keep the lane changes within its 2-σ one.

use crate::prediction::Gaussian2;

/// Smallest degrees of freedom a Student-t step may have: below 1 the law has no mean, and the
/// predicted mean would not be the law's.
pub const MIN_DOF: f64 = 1.0;

/// The tail of a step's law; the centre and scale are the step's [`Gaussian2`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tail {
    /// The bivariate Gaussian itself.
    Gaussian,
    /// A bivariate Student t with this many degrees of freedom (finite, `>= MIN_DOF`).
    StudentT {
        /// Degrees of freedom `ν`.
        dof: f64,
    },
}

impl Tail {
    /// The tail with `dof` degrees of freedom; `None`, or an infinite `dof`, is the Gaussian.
    pub fn from_dof(dof: Option<f64>) -> Self {
        match dof {
            Some(dof) if dof.is_finite() => Self::StudentT { dof },
            _ => Self::Gaussian,
        }
    }

    /// The degrees of freedom (infinite for the Gaussian).
    pub fn dof(self) -> f64 {
        match self {
            Self::Gaussian => f64::INFINITY,
            Self::StudentT { dof } => dof,
        }
    }

    /// True when the parameters describe a law with a mean (a Student t needs `dof >= 1`).
    pub fn is_valid(self) -> bool {
        match self {
            Self::Gaussian => true,
            Self::StudentT { dof } => dof.is_finite() && dof >= MIN_DOF,
        }
    }

    /// `P(d² <= r_m)`: the mass inside the ellipse of squared Mahalanobis radius `r`.
    pub fn mass_within(self, r: f64) -> f64 {
        let r = r.max(0.0);
        match self {
            Self::Gaussian => -(-0.5 * r).exp_m1(),
            Self::StudentT { dof } => -(-0.5 * dof * (r / dof).ln_1p()).exp_m1(),
        }
    }

    /// The squared Mahalanobis radius `r` with `P(d² > r) = survival` (`survival` in (0, 1]):
    /// the inverse of [`Self::mass_within`] read from the other end, which keeps full precision
    /// far out in the tail (a draw's radius, see [`Prediction::sample`]).
    ///
    /// [`Prediction::sample`]: crate::Prediction::sample
    pub fn radius_sq_for_survival(self, survival: f64) -> f64 {
        match self {
            Self::Gaussian => -2.0 * survival.ln(),
            Self::StudentT { dof } => dof * (-2.0 / dof * survival.ln()).exp_m1(),
        }
    }

    /// The squared Mahalanobis radius of the highest-density ellipse holding `mass` (in
    /// [0, 1)); for a Gaussian, 1 at mass 0.393 and 4 at 0.865 (the 1-σ and 2-σ ellipses).
    ///
    /// ```
    /// use trajrisk_core::law::Tail;
    /// let one_sigma = trajrisk_core::metrics::CALIBRATED_COVERAGE_1SIGMA;
    /// assert!((Tail::Gaussian.radius_sq_for_mass(one_sigma) - 1.0).abs() < 1e-12);
    /// // A t with 2 degrees of freedom needs a wider ellipse for the same mass.
    /// assert!(Tail::StudentT { dof: 2.0 }.radius_sq_for_mass(one_sigma) > 1.2);
    /// ```
    pub fn radius_sq_for_mass(self, mass: f64) -> f64 {
        match self {
            // 1 - (1 - mass) loses nothing for the masses of interest; ln_1p is exact near 0.
            Self::Gaussian => -2.0 * (-mass).ln_1p(),
            Self::StudentT { .. } => self.radius_sq_for_survival(1.0 - mass),
        }
    }

    /// Negative log-likelihood (natural log, positions in metres) of `(x_m, y_m)` under the
    /// law centred and scaled by `g`.
    pub fn nll(self, g: &Gaussian2, x_m: f64, y_m: f64) -> f64 {
        match self {
            Self::Gaussian => g.nll(x_m, y_m),
            Self::StudentT { dof } => {
                let d2 = g.mahalanobis_sq(x_m, y_m);
                (2.0 * std::f64::consts::PI).ln()
                    + g.sigma_x_m.ln()
                    + g.sigma_y_m.ln()
                    + 0.5 * (1.0 - g.rho * g.rho).ln()
                    + (0.5 * dof + 1.0) * (d2 / dof).ln_1p()
            }
        }
    }

    /// `P(|x - mu_x| <= q sigma_x)` of one coordinate's marginal (a Gaussian, or a Student t
    /// with the same degrees of freedom: the t's marginals are t).
    pub fn axis_mass_within(self, q: f64) -> f64 {
        match self {
            Self::Gaussian => erf(q.abs() / std::f64::consts::SQRT_2),
            Self::StudentT { dof } => student_axis_mass(dof, q, student_axis_total(dof)),
        }
    }

    /// The half-width `q` (in sigmas) of the central interval of one coordinate's marginal that
    /// holds what `|z| <= 1` holds for a Gaussian (0.683): 1 for the Gaussian, wider for a t.
    pub fn axis_one_sigma(self) -> f64 {
        match self {
            Self::Gaussian => 1.0,
            Self::StudentT { dof } => {
                let target = erf(std::f64::consts::FRAC_1_SQRT_2);
                // The normaliser is the same for every q of the search.
                let total = student_axis_total(dof);
                let mass = |q: f64| student_axis_mass(dof, q, total);
                // The mass rises with q; the Gaussian's 1 is a lower bound for ν >= 1.
                let (mut lo, mut hi) = (1.0f64, 2.0f64);
                while mass(hi) < target {
                    hi *= 2.0;
                }
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if mass(mid) < target {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                0.5 * (lo + hi)
            }
        }
    }
}

/// `P(|x| <= q)` of a univariate t with `dof` degrees of freedom, `total` its
/// [`student_axis_total`]: with `x = sqrt(ν) tan θ` the density dx becomes `cos^(ν-1) θ dθ`
/// on (-π/2, π/2), so the mass is a ratio of two integrals of a bounded function.
fn student_axis_mass(dof: f64, q: f64, total: f64) -> f64 {
    cos_power_integral(dof - 1.0, (q.abs() / dof.sqrt()).atan()) / total
}

/// The normaliser of [`student_axis_mass`], `∫_0^(π/2) cos^(ν-1) θ dθ`.
fn student_axis_total(dof: f64) -> f64 {
    cos_power_integral(dof - 1.0, std::f64::consts::FRAC_PI_2)
}

/// `∫_0^upper cos^a θ dθ` for `a >= 0` and `upper <= π/2` (Simpson's rule; `cos^a` is bounded
/// and only its derivative may be unbounded, at π/2, so 4096 intervals give ~1e-6 relative).
fn cos_power_integral(a: f64, upper: f64) -> f64 {
    const N: usize = 4096;
    let h = upper / N as f64;
    let f = |t: f64| t.cos().max(0.0).powf(a);
    let mut sum = f(0.0) + f(upper);
    for i in 1..N {
        sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    sum * h / 3.0
}

fn erf(x: f64) -> f64 {
    libm::erf(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_masses_match_closed_forms() {
        // Gaussian: the chi-square law with 2 degrees of freedom.
        assert!((Tail::Gaussian.mass_within(1.0) - (1.0 - (-0.5f64).exp())).abs() < 1e-15);
        // t with 2 dof: P(d² <= r) = r / (2 + r).
        let t2 = Tail::StudentT { dof: 2.0 };
        assert!((t2.mass_within(3.0) - 0.6).abs() < 1e-15);
        for tail in [Tail::Gaussian, t2, Tail::StudentT { dof: 1.3 }] {
            for mass in [0.1, 0.393, 0.865, 0.99] {
                let r = tail.radius_sq_for_mass(mass);
                assert!(
                    (tail.mass_within(r) - mass).abs() < 1e-12,
                    "{tail:?} {mass}"
                );
                let s = tail.radius_sq_for_survival(1.0 - mass);
                assert!((s - r).abs() < 1e-9 * r.max(1.0));
            }
        }
        // Many degrees of freedom approach the Gaussian.
        let t_big = Tail::StudentT { dof: 1e6 };
        let two_sigma = crate::metrics::CALIBRATED_COVERAGE_2SIGMA;
        assert!((t_big.radius_sq_for_mass(two_sigma) - 4.0).abs() < 1e-4);
    }

    #[test]
    fn student_density_integrates_to_one_and_matches_its_mass() {
        // Numerical integral of the density over the plane in polar coordinates of the
        // whitened point (d² = r²), against 1 and against mass_within.
        let g = Gaussian2 {
            mu_x_m: 1.0,
            mu_y_m: -0.5,
            sigma_x_m: 2.0,
            sigma_y_m: 0.5,
            rho: 0.4,
        };
        let tail = Tail::StudentT { dof: 2.5 };
        // Area element of the whitened plane mapped back: 2π r dr times sqrt|Σ|.
        let det_sqrt = g.sigma_x_m * g.sigma_y_m * (1.0 - g.rho * g.rho).sqrt();
        let density_at_radius = |r: f64| {
            // A point at whitened radius r along the first axis.
            let x = g.mu_x_m + g.sigma_x_m * r;
            let y = g.mu_y_m + g.sigma_y_m * g.rho * r;
            (-tail.nll(&g, x, y)).exp()
        };
        let mass_to = |r_max: f64| {
            let n = 200_000;
            let h = r_max / n as f64;
            (0..n)
                .map(|i| {
                    let r = (i as f64 + 0.5) * h;
                    density_at_radius(r) * 2.0 * std::f64::consts::PI * r * h * det_sqrt
                })
                .sum::<f64>()
        };
        let m = mass_to(1.5);
        assert!((m - tail.mass_within(1.5 * 1.5)).abs() < 1e-6, "{m}");
        // The rest of the plane: the tail beyond r = 1e4 holds (1 + 1e8/2.5)^-1.25 ~ 3e-10.
        assert!((mass_to(1e4) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn axis_masses_match_closed_forms() {
        // Cauchy (ν = 1): 2/π atan(q); ν = 2: q / sqrt(2 + q²); Gaussian: 0.6827 at 1.
        let q = 1.7;
        let cauchy = Tail::StudentT { dof: 1.0 }.axis_mass_within(q);
        assert!((cauchy - 2.0 / std::f64::consts::PI * q.atan()).abs() < 1e-9);
        let t2 = Tail::StudentT { dof: 2.0 }.axis_mass_within(q);
        assert!((t2 - q / (2.0 + q * q).sqrt()).abs() < 1e-6, "{t2}");
        assert!((Tail::Gaussian.axis_mass_within(1.0) - 0.682_689_492).abs() < 1e-6);
        assert!((Tail::Gaussian.axis_mass_within(2.0) - 0.954_499_736).abs() < 1e-6);
        // ν = 2: q / sqrt(2 + q²) = 0.6827 gives q = sqrt(2 p² / (1 - p²)).
        let p: f64 = 0.682_689_492_137;
        let want = (2.0 * p * p / (1.0 - p * p)).sqrt();
        let got = Tail::StudentT { dof: 2.0 }.axis_one_sigma();
        assert!((got - want).abs() < 1e-5, "{got} {want}");
        assert_eq!(Tail::Gaussian.axis_one_sigma(), 1.0);
        // Many degrees of freedom: the Gaussian's 1.
        assert!((Tail::StudentT { dof: 1e5 }.axis_one_sigma() - 1.0).abs() < 1e-3);
    }

    #[test]
    fn validity_needs_a_mean() {
        assert!(Tail::Gaussian.is_valid());
        assert!(Tail::StudentT { dof: 1.0 }.is_valid());
        assert!(!Tail::StudentT { dof: 0.9 }.is_valid());
        assert!(!Tail::StudentT { dof: f64::NAN }.is_valid());
        assert_eq!(Tail::from_dof(Some(f64::INFINITY)), Tail::Gaussian);
        assert_eq!(Tail::from_dof(None), Tail::Gaussian);
    }
}
