//! Mixtures of per-step laws (a predictor's manoeuvre modes, each with its probability) and
//! what the field scores them by: the mixture's density and NLL, whether a point lies in its
//! highest-density region of a given mass (estimated by draws: a mixture's regions have no
//! closed form), and the accumulator of minimum ADE/FDE, miss rate, manoeuvre accuracy and
//! Brier score.

use serde::{Deserialize, Serialize};

use crate::law::Tail;
use crate::prediction::Gaussian2;

/// One mode's law at one step: its probability, location and scale, and tail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Component {
    /// The mode's probability (the components of a mixture sum to 1).
    pub weight: f64,
    /// Location and scale.
    pub gaussian: Gaussian2,
    /// Gaussian or Student t.
    pub tail: Tail,
}

/// Natural log of the mixture's density at `(x_m, y_m)` (log-sum-exp, so far tails stay
/// finite).
pub fn log_density(mixture: &[Component], x_m: f64, y_m: f64) -> f64 {
    let logs = mixture
        .iter()
        .filter(|c| c.weight > 0.0)
        .map(|c| c.weight.ln() - c.tail.nll(&c.gaussian, x_m, y_m));
    let max = logs.clone().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + logs.map(|l| (l - max).exp()).sum::<f64>().ln()
}

/// One point drawn from the mixture with three uniforms in [0, 1): the first picks the
/// component by weight, the other two are the radius's survival and the direction's
/// fraction of a turn (see [`crate::Prediction::sample`]).
pub fn draw(mixture: &[Component], u_mode: f64, u_survival: f64, u_angle: f64) -> [f64; 2] {
    let mut acc = 0.0;
    let mut pick = mixture.len() - 1;
    for (i, c) in mixture.iter().enumerate() {
        acc += c.weight;
        if u_mode < acc {
            pick = i;
            break;
        }
    }
    let c = &mixture[pick];
    let survival = (1.0 - u_survival).max(f64::EPSILON);
    let r = c.tail.radius_sq_for_survival(survival).sqrt();
    let (s, co) = (std::f64::consts::TAU * u_angle).sin_cos();
    c.gaussian.at_whitened([r * co, r * s])
}

/// For each of `masses`, whether `(x_m, y_m)` lies in the mixture's highest-density region
/// of that mass, `{p : f(p) >= c}` with `P(f(X) >= c) = mass`, estimated from `draws` points
/// drawn with `uniform` (a source of uniforms in [0, 1)): the point is inside when its
/// density is at least that of the draw ranked `ceil(mass * draws)` by density.
pub fn in_highest_density_region(
    mixture: &[Component],
    x_m: f64,
    y_m: f64,
    masses: &[f64],
    draws: usize,
    uniform: &mut dyn FnMut() -> f64,
    scratch: &mut Vec<f64>,
) -> Vec<bool> {
    scratch.clear();
    for _ in 0..draws {
        let p = draw(mixture, uniform(), uniform(), uniform());
        scratch.push(log_density(mixture, p[0], p[1]));
    }
    scratch.sort_unstable_by(|a, b| b.total_cmp(a));
    let here = log_density(mixture, x_m, y_m);
    masses
        .iter()
        .map(|&m| {
            let rank = ((m * draws as f64).ceil() as usize).clamp(1, draws.max(1));
            scratch.get(rank - 1).is_some_and(|&c| here >= c)
        })
        .collect()
}

/// What a multimodal prediction reaches on a set of windows, beside the per-horizon figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeMetrics {
    /// Modes per prediction.
    pub modes: usize,
    /// Minimum over the modes of the average displacement error of their means, m.
    pub min_ade_m: f64,
    /// Minimum over the modes of the final displacement error, m.
    pub min_fde_m: f64,
    /// Fraction of windows whose minimum final displacement error exceeds 2 m.
    pub miss_rate_2m: f64,
    /// Fraction of the labelled windows whose most probable mode is their manoeuvre.
    pub manoeuvre_accuracy: Option<f64>,
    /// Brier score of the lateral class over the labelled windows: the mean of
    /// `sum_c (p_c - [c = label])^2` (0 perfect; 2/3 for a uniform guess).
    pub brier_lateral: Option<f64>,
}

/// Sums for [`ModeMetrics`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModeAccumulator {
    modes: usize,
    windows: usize,
    sum_min_ade: f64,
    sum_min_fde: f64,
    misses: usize,
    labelled: usize,
    correct: usize,
    brier_sum: f64,
}

/// A window is a miss when its best mode ends farther than this from the truth, m.
pub const MISS_DISTANCE_M: f64 = 2.0;

impl ModeAccumulator {
    /// An accumulator for predictions of `modes` modes.
    pub fn new(modes: usize) -> Self {
        Self {
            modes,
            ..Self::default()
        }
    }

    /// Adds one window: each mode's mean path, the true path, and, when its manoeuvre is
    /// known, whether the most probable mode is it and the lateral class probabilities with
    /// the lateral label.
    pub fn add(
        &mut self,
        mode_means: &[Vec<[f64; 2]>],
        truth: &[[f64; 2]],
        label: Option<(bool, &[f64], usize)>,
    ) {
        let dist = |p: &[f64; 2], t: &[f64; 2]| (p[0] - t[0]).hypot(p[1] - t[1]);
        let (mut best_ade, mut best_fde) = (f64::INFINITY, f64::INFINITY);
        for path in mode_means {
            let ade = path.iter().zip(truth).map(|(p, t)| dist(p, t)).sum::<f64>()
                / truth.len().max(1) as f64;
            best_ade = best_ade.min(ade);
            if let (Some(p), Some(t)) = (path.last(), truth.last()) {
                best_fde = best_fde.min(dist(p, t));
            }
        }
        self.windows += 1;
        self.sum_min_ade += best_ade;
        self.sum_min_fde += best_fde;
        self.misses += usize::from(best_fde > MISS_DISTANCE_M);
        if let Some((correct, lateral_p, lateral_label)) = label {
            self.labelled += 1;
            self.correct += usize::from(correct);
            self.brier_sum += lateral_p
                .iter()
                .enumerate()
                .map(|(c, &p)| (p - f64::from(u8::from(c == lateral_label))).powi(2))
                .sum::<f64>();
        }
    }

    /// The figures over everything added (zeros when nothing was).
    pub fn finish(&self) -> ModeMetrics {
        let n = self.windows.max(1) as f64;
        let labelled = (self.labelled > 0).then_some(self.labelled as f64);
        ModeMetrics {
            modes: self.modes,
            min_ade_m: self.sum_min_ade / n,
            min_fde_m: self.sum_min_fde / n,
            miss_rate_2m: self.misses as f64 / n,
            manoeuvre_accuracy: labelled.map(|l| self.correct as f64 / l),
            brier_lateral: labelled.map(|l| self.brier_sum / l),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{CALIBRATED_COVERAGE_1SIGMA, CALIBRATED_COVERAGE_2SIGMA};

    fn gaussian(x: f64, y: f64, s: f64) -> Gaussian2 {
        Gaussian2 {
            mu_x_m: x,
            mu_y_m: y,
            sigma_x_m: s,
            sigma_y_m: s,
            rho: 0.0,
        }
    }

    fn rng(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            // splitmix64
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn one_gaussian_regions_are_its_sigma_circles() {
        // A single Gaussian's region of mass 0.393 is its 1-sigma circle, 0.865 its 2-sigma.
        let mix = [Component {
            weight: 1.0,
            gaussian: gaussian(0.0, 0.0, 1.0),
            tail: Tail::Gaussian,
        }];
        let masses = [CALIBRATED_COVERAGE_1SIGMA, CALIBRATED_COVERAGE_2SIGMA];
        let mut u = rng(1);
        let mut scratch = Vec::new();
        let at = |r: f64, u: &mut dyn FnMut() -> f64, scratch: &mut Vec<f64>| {
            in_highest_density_region(&mix, r, 0.0, &masses, 4000, u, scratch)
        };
        assert_eq!(at(0.9, &mut u, &mut scratch), [true, true]);
        assert_eq!(at(1.1, &mut u, &mut scratch), [false, true]);
        assert_eq!(at(1.9, &mut u, &mut scratch), [false, true]);
        assert_eq!(at(2.1, &mut u, &mut scratch), [false, false]);
    }

    #[test]
    fn far_apart_equal_modes_have_the_union_of_their_circles() {
        // Two equal, well separated unit Gaussians: the region of mass m is the union of each
        // one's circle of mass m (the density outside the circles is below the density on
        // them, and the other mode adds nothing there).
        let mix = [
            Component {
                weight: 0.5,
                gaussian: gaussian(0.0, 0.0, 1.0),
                tail: Tail::Gaussian,
            },
            Component {
                weight: 0.5,
                gaussian: gaussian(0.0, 40.0, 1.0),
                tail: Tail::Gaussian,
            },
        ];
        let masses = [CALIBRATED_COVERAGE_1SIGMA, CALIBRATED_COVERAGE_2SIGMA];
        let mut u = rng(2);
        let mut scratch = Vec::new();
        for (x, y, want) in [
            (0.0, 0.9, [true, true]),
            (0.0, 41.1, [false, true]),
            (1.9, 40.0, [false, true]),
            (0.0, 20.0, [false, false]),
            (0.0, -2.1, [false, false]),
        ] {
            let got = in_highest_density_region(&mix, x, y, &masses, 4000, &mut u, &mut scratch);
            assert_eq!(got, want, "({x}, {y})");
        }
        // Unequal weights: the heavier mode's region is wider than its own circle of that
        // mass, the lighter one's narrower, so a point at 1.1 sigma of the heavy mode is in.
        let lopsided = [
            Component {
                weight: 0.8,
                ..mix[0]
            },
            Component {
                weight: 0.2,
                ..mix[1]
            },
        ];
        let got = in_highest_density_region(
            &lopsided,
            1.1,
            0.0,
            &masses[..1],
            4000,
            &mut u,
            &mut scratch,
        );
        assert_eq!(got, [true]);
    }

    #[test]
    fn log_density_of_a_mixture_is_the_weighted_sum() {
        let a = gaussian(0.0, 0.0, 1.0);
        let b = gaussian(3.0, 0.0, 2.0);
        let mix = [
            Component {
                weight: 0.3,
                gaussian: a,
                tail: Tail::Gaussian,
            },
            Component {
                weight: 0.7,
                gaussian: b,
                tail: Tail::StudentT { dof: 3.0 },
            },
        ];
        let want = 0.3 * (-a.nll(1.0, 0.5)).exp()
            + 0.7 * (-Tail::StudentT { dof: 3.0 }.nll(&b, 1.0, 0.5)).exp();
        assert!((log_density(&mix, 1.0, 0.5) - want.ln()).abs() < 1e-12);
    }

    #[test]
    fn mode_figures_take_the_best_mode_and_score_the_classes() {
        let mut acc = ModeAccumulator::new(2);
        let truth = vec![[1.0, 0.0], [2.0, 0.0]];
        let near = vec![[1.0, 0.0], [2.0, 1.0]];
        let far = vec![[1.0, 3.0], [2.0, 3.0]];
        acc.add(
            &[far.clone(), near],
            &truth,
            Some((true, &[1.0, 0.0, 0.0], 0)),
        );
        acc.add(&[far], &truth, Some((false, &[0.5, 0.5, 0.0], 1)));
        let m = acc.finish();
        assert!((m.min_ade_m - (0.5 + 3.0) / 2.0).abs() < 1e-12);
        assert!((m.min_fde_m - 2.0).abs() < 1e-12);
        assert!((m.miss_rate_2m - 0.5).abs() < 1e-12);
        assert_eq!(m.manoeuvre_accuracy, Some(0.5));
        assert!((m.brier_lateral.unwrap() - 0.25).abs() < 1e-12);
    }
}
