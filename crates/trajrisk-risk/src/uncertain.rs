//! The uncertainty-aware assessment (beyond the paper): the other vehicles' manoeuvre modes and
//! the predicted laws around them turned into weighted draws, assessed with the same risk
//! function, and the decision made over the resulting probability of contact.
//!
//! A vehicle's modes come from the scene (`others[].modes`) or, for a unimodal prediction,
//! from `predicted` with the law a predictor gives beside it. With `K` draws (`samples`), the
//! draws are spread over a vehicle's modes by probability, `K` in total per vehicle (every
//! mode at least one; largest remainders for the rest), each draw of mode `m` weighing
//! `p_m / n_m`, so that every mode weighs exactly its probability whatever the rounding: a
//! mode of probability 0.005 adds at most 0.005 to the probability of contact. A mode with
//! a law is drawn from it with one radius quantile and one direction per trajectory
//! ([`Prediction::sample`]: every step's marginal exactly the law, every draw as smooth as the
//! mean); a mode without one is its path. Without draws, each mode is its path, weighted by its
//! probability. Vehicles are independent: `E[Risk(t)] = 1 - prod_i E[1 - risk_i(t)]` and
//! `P(contact) = 1 - prod_i (1 - P_i)`, `P_i` the weighted fraction of vehicle i's draws that
//! touch the ego (see [`crate::assess_draws`]).

use rand::{RngExt, SeedableRng};
use serde::Serialize;
use trajrisk_core::Prediction;
use trajrisk_core::scene::{Scene, SceneVehicle};

use crate::RiskError;
use crate::assessment::{Assessment, Draws, assess_draws, draw_probabilities};
use crate::candidate::Lateral;
use crate::config::RiskConfig;

/// One mode of a vehicle as the draws see it: probability, path and law (if any).
struct Mode<'a> {
    probability: f64,
    path: &'a [[f64; 2]],
    law: Option<Prediction>,
}

/// The modes of `v`: the scene's, or `predicted` with `law` as one mode of probability 1;
/// their laws only `with_laws` (draws around the paths; else the paths alone are drawn).
fn modes_of<'a>(
    v: &'a SceneVehicle,
    law: Option<&Prediction>,
    step_s: f64,
    with_laws: bool,
) -> Vec<Mode<'a>> {
    match (&v.modes, &v.predicted) {
        (Some(modes), _) => modes
            .iter()
            .map(|m| Mode {
                probability: m.probability,
                path: &m.predicted,
                law: if with_laws { m.law(step_s) } else { None },
            })
            .collect(),
        (None, Some(path)) => vec![Mode {
            probability: 1.0,
            path,
            law: if with_laws { law.cloned() } else { None },
        }],
        (None, None) => Vec::new(),
    }
}

/// Draws per mode: `total` spread by probability, every mode at least one (largest
/// remainders for the rest; ties to the earlier mode).
pub fn allocate_draws(probabilities: &[f64], total: usize) -> Vec<usize> {
    let m = probabilities.len();
    let total = total.max(m);
    let spare = (total - m) as f64;
    let exact: Vec<f64> = probabilities.iter().map(|p| p * spare).collect();
    let mut counts: Vec<usize> = exact.iter().map(|e| 1 + e.floor() as usize).collect();
    let mut left = total.saturating_sub(counts.iter().sum());
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| {
        let (ra, rb) = (exact[a] - exact[a].floor(), exact[b] - exact[b].floor());
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    for &i in order.iter().cycle().take(m * 2) {
        if left == 0 {
            break;
        }
        counts[i] += 1;
        left -= 1;
    }
    counts
}

/// Draws one trajectory's radius survival in (0, 1) and direction in [0, 2π) (for a
/// Gaussian, the two uniforms of a Box-Muller pair).
fn draw(rng: &mut impl rand::Rng) -> (f64, f64) {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (u1, 2.0 * std::f64::consts::PI * u2)
}

/// The weighted draws of every vehicle of `scene` (see the module docs): `laws[i]` is the law
/// around vehicle i's `predicted` path (ignored for a vehicle with `modes`, which carry their
/// own); `k` draws per vehicle (0: the modes' paths), seeded. A vehicle with one mode and no
/// law keeps the scene's own motion.
pub fn mode_draws(scene: &Scene, laws: &[Option<Prediction>], k: usize, seed: u64) -> Draws {
    let modes: Vec<Vec<Mode>> = scene
        .others
        .iter()
        .enumerate()
        .map(|(i, v)| modes_of(v, laws.get(i).and_then(Option::as_ref), scene.step_s, k > 0))
        .collect();
    // Per vehicle: its draws, one entry per draw (the mode it comes from), and its runs.
    let mut plan: Vec<Vec<usize>> = Vec::with_capacity(modes.len());
    let mut groups: Vec<Vec<(usize, f64)>> = Vec::with_capacity(modes.len());
    for m in &modes {
        // Laws are only kept with draws (k > 0).
        let drawn = m.len() > 1 || m.iter().any(|mode| mode.law.is_some());
        if !drawn {
            plan.push(Vec::new());
            groups.push(Vec::new());
            continue;
        }
        let probabilities: Vec<f64> = m.iter().map(|mode| mode.probability).collect();
        let counts = if k == 0 {
            vec![1; m.len()]
        } else {
            allocate_draws(&probabilities, k)
        };
        plan.push(
            counts
                .iter()
                .enumerate()
                .flat_map(|(mode, &n)| std::iter::repeat_n(mode, n))
                .collect(),
        );
        groups.push(
            counts
                .iter()
                .zip(&probabilities)
                .map(|(&n, &p)| (n, p))
                .collect(),
        );
    }
    let n_scenes = plan.iter().map(Vec::len).max().unwrap_or(0);
    let mut offset_rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x6d6f_6465_7321);
    let offsets: Vec<usize> = modes
        .iter()
        .map(|m| {
            if m.len() > 1 && n_scenes > 1 {
                offset_rng.random_range(0..n_scenes)
            } else {
                0
            }
        })
        .collect();
    // Draw d of every vehicle, d = 0, 1, ...: the draws of one trajectory consume the
    // generator in that order (one (survival, angle) pair per vehicle with a law).
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut paths: Vec<Vec<Vec<[f64; 2]>>> =
        plan.iter().map(|p| Vec::with_capacity(p.len())).collect();
    for d in 0..n_scenes {
        for (i, p) in plan.iter().enumerate() {
            let Some(&mode) = p.get(d) else { continue };
            let mode = &modes[i][mode];
            let path = match &mode.law {
                Some(law) => {
                    let (survival, angle_rad) = draw(&mut rng);
                    law.sample(survival, angle_rad)
                }
                None => mode.path.to_vec(),
            };
            paths[i].push(path);
        }
    }
    let mut base = scene.clone();
    for v in &mut base.others {
        v.predicted = v.most_probable_path().map(<[_]>::to_vec);
        v.modes = None;
    }
    let scenes = (0..n_scenes)
        .map(|s| {
            let mut sc = base.clone();
            for (i, v) in sc.others.iter_mut().enumerate() {
                let n = paths[i].len();
                if n > 0 {
                    // Scene s holds draw d with (d + offset) % scenes = s.
                    let d = (s + n_scenes - offsets[i] % n_scenes) % n_scenes;
                    if let Some(p) = paths[i].get(d) {
                        v.predicted = Some(p.clone());
                    }
                }
            }
            sc
        })
        .collect();
    Draws {
        scenes,
        groups,
        offsets,
    }
}

/// One candidate under uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UncertainCandidate {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Longitudinal acceleration a_x, m/s².
    pub accel_mps2: f64,
    /// max over t of E[Risk(t)]: the peak of the expected risk (not an expected maximum).
    pub max_expected_risk: f64,
    /// E[max over t of Risk(t)]: the mean over the sampled scenes of each scene's peak.
    pub expected_max_risk: f64,
    /// P(contact within the horizon) over the modes and draws, vehicles independent:
    /// `1 - prod_i (1 - P_i)`; near the lower end of what the per-step marginals allow (see
    /// ARCHITECTURE.md).
    pub collision_probability: f64,
}

/// The uncertainty-aware assessment: expected risk maps (same layout as the mean mode's) and
/// per-candidate summaries, candidates in the mean mode's order.
#[derive(Debug, Clone, PartialEq)]
pub struct UncertainAssessment {
    /// Draws per vehicle.
    pub samples: usize,
    /// Per lateral behaviour, E[Risk(t)] row-major `[accel][time]`, as `Assessment::maps`.
    pub expected_maps: Vec<Vec<f64>>,
    /// Per candidate of the mean assessment.
    pub candidates: Vec<UncertainCandidate>,
}

/// Assesses `k` weighted draws of every vehicle's modes and laws (see the module docs) in the
/// layout of `mean` (the [`crate::assess`] of `scene`), and decides `mean` again over the
/// draws' probabilities of contact: its candidates' `collision_probability`, admissibility,
/// optional behaviours and recommendation then follow the draws. `laws[i]` is the law around
/// vehicle i's `predicted` path (`None`: certain), seeded by `seed`.
pub fn assess_uncertain(
    scene: &Scene,
    laws: &[Option<Prediction>],
    mean: &mut Assessment,
    config: &RiskConfig,
    k: usize,
    seed: u64,
) -> Result<UncertainAssessment, RiskError> {
    let draws = mode_draws(scene, laws, k, seed);
    let e = assess_draws(scene, &draws, config)?;
    if e.collision_probability.len() != mean.candidates.len() {
        return Err(RiskError::Samples);
    }
    for (i, c) in mean.candidates.iter_mut().enumerate() {
        c.collision_probability = e.collision_probability[i];
        c.collision_probability_ahead = e.collision_probability_ahead[i];
    }
    mean.decide(scene.ego.state.ax_mps2, config);
    let candidates = mean
        .candidates
        .iter()
        .enumerate()
        .map(|(i, c)| UncertainCandidate {
            lateral: c.lateral,
            accel_mps2: c.accel_mps2,
            max_expected_risk: e.max_expected_risk[i],
            expected_max_risk: e.expected_max_risk[i],
            collision_probability: e.collision_probability[i],
        })
        .collect();
    Ok(UncertainAssessment {
        samples: k,
        expected_maps: e.maps.into_iter().map(|m| m.risk).collect(),
        candidates,
    })
}

/// The decision of [`assess_uncertain`] alone: `mean`'s candidates get the draws'
/// probabilities of contact and `mean` is decided again, exactly as there, without the
/// expected maps and risk peaks (a fraction of the work: per draw only whether and where it
/// touches), for callers that keep only the decision and the probabilities (the replay).
pub fn decide_uncertain(
    scene: &Scene,
    laws: &[Option<Prediction>],
    mean: &mut Assessment,
    config: &RiskConfig,
    k: usize,
    seed: u64,
) -> Result<(), RiskError> {
    let draws = mode_draws(scene, laws, k, seed);
    let (p, p_ahead) = draw_probabilities(scene, &draws, config)?;
    if p.len() != mean.candidates.len() {
        return Err(RiskError::Samples);
    }
    for (c, (p, p_ahead)) in mean.candidates.iter_mut().zip(p.into_iter().zip(p_ahead)) {
        c.collision_probability = p;
        c.collision_probability_ahead = p_ahead;
    }
    mean.decide(scene.ego.state.ax_mps2, config);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use trajrisk_core::Gaussian2;

    #[test]
    fn draws_are_spread_by_probability_with_every_mode_drawn() {
        assert_eq!(allocate_draws(&[0.7, 0.3], 100), vec![70, 30]);
        assert_eq!(allocate_draws(&[0.995, 0.005], 100), vec![99, 1]);
        let six = allocate_draws(&[0.4, 0.2, 0.2, 0.1, 0.06, 0.04], 100);
        assert_eq!(six.iter().sum::<usize>(), 100);
        assert!(six.iter().all(|&n| n >= 1));
        assert_eq!(allocate_draws(&[0.5, 0.5], 1), vec![1, 1]);
        assert_eq!(allocate_draws(&[1.0], 7), vec![7]);
    }

    #[test]
    fn sampled_trajectories_have_the_predicted_marginals() {
        let p = Prediction::gaussian(
            0.2,
            (1..=25)
                .map(|k| Gaussian2 {
                    mu_x_m: 6.0 * k as f64,
                    mu_y_m: 2.0,
                    sigma_x_m: 0.1 * k as f64,
                    sigma_y_m: 0.02 * k as f64,
                    rho: 0.5,
                })
                .collect(),
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let n = 20_000;
        let draws: Vec<Vec<[f64; 2]>> = (0..n)
            .map(|_| {
                let (survival, angle_rad) = draw(&mut rng);
                p.sample(survival, angle_rad)
            })
            .collect();
        for k in [0, 12, 24] {
            let g = p.steps[k];
            let mx = draws.iter().map(|d| d[k][0]).sum::<f64>() / n as f64;
            let my = draws.iter().map(|d| d[k][1]).sum::<f64>() / n as f64;
            let vx = draws.iter().map(|d| (d[k][0] - mx).powi(2)).sum::<f64>() / n as f64;
            let vy = draws.iter().map(|d| (d[k][1] - my).powi(2)).sum::<f64>() / n as f64;
            let cxy = draws
                .iter()
                .map(|d| (d[k][0] - mx) * (d[k][1] - my))
                .sum::<f64>()
                / n as f64;
            assert!((mx - g.mu_x_m).abs() < 4.0 * g.sigma_x_m / (n as f64).sqrt());
            assert!((vx.sqrt() / g.sigma_x_m - 1.0).abs() < 0.03);
            assert!((vy.sqrt() / g.sigma_y_m - 1.0).abs() < 0.03);
            let rho = cxy / (vx.sqrt() * vy.sqrt());
            assert!((rho - g.rho).abs() < 0.03, "{rho}");
        }
    }
}
