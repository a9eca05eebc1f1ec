//! The decision, as the paper reads its maps (section VI), made over the probability of
//! contact: the set of acceptable behaviours, and the one of them that changes least.
//!
//! Under `decision = "collision_probability"` (the default):
//! - A candidate is *admissible* when (1) its probability of contact within the horizon (over
//!   the vehicles' modes and, after [`crate::assess_uncertain`], the draws within them) is at
//!   most `max_collision_probability`, (2) its box touches nobody under the most probable
//!   prediction, and (3) it passes the risk criterion `risk_criterion`: by default (`"rise"`)
//!   how far its union risk rises above Risk(t0) is at most `admissible_rise` above the lowest
//!   such rise among the candidates meeting (1) and (2). The rise, not the peak: in dense
//!   traffic every candidate starts at the same Risk(t0) (about 0.9 behind a close leader),
//!   which is then every candidate's peak, so a peak criterion admits them all, while the
//!   rise still tells a candidate that raises the risk from one that lowers it. `"peak"` is
//!   the paper's reading (max_t Risk(t)), `"mean"` the risk averaged over the horizon (it
//!   also ranks lane changes into emptier lanes above keeping a safe lane, and its
//!   recommendations change a_x twice as much on replayed traffic), `"none"` no criterion.
//! - The *optional behaviours*: per lateral behaviour, the a_x intervals of admissible
//!   candidates (contiguous runs on the a_x grid).
//! - The *recommended* candidate: the admissible one that changes least from what the ego is
//!   doing: keep the lane before changing it (keep, then left, then right), then the a_x
//!   nearest the ego's current acceleration (on an exact tie, the lower a_x). When none is
//!   admissible: of the candidates within `fallback_probability_margin` of the lowest
//!   probability of contact, those with the lowest probability of the contacts they are
//!   answerable for (`fallback_ranking = "lane"`: keeping the lane, a vehicle ahead of the ego,
//!   since from behind the follower is; changing lanes, any vehicle, since the followers in the
//!   target lane are the lane changer's to yield to; `"ahead"`: a vehicle ahead; within
//!   `fallback_answerable_tolerance`, which the draws cannot tell apart), then the lowest
//!   probability of contact (within `tie_tolerance`), then the latest first contact under the
//!   most probable prediction (a contact-free candidate counts as
//!   latest; contacts within `ttc_tolerance_s` tie), then the lowest criterion value (within
//!   `tie_tolerance`), then the least change; flagged as not admissible, with the reason.
//!
//! `decision = "mean_contact"` keeps the rule of contacts under the prediction alone: admissible
//! when contact-free and the peak risk is at most `admissible_rise` above the lowest
//! contact-free peak; when none is, the latest first contact, then the lowest peak, then the
//! least change. Without modes and draws, the probability of contact is 0 or 1 from the
//! prediction, and both rules coincide but for the criterion.

use serde::Serialize;

use crate::candidate::Lateral;
use crate::config::{DecisionRule, FallbackRanking, RiskConfig, RiskCriterion};
use crate::{CandidateRisk, RiskMap};

/// The admissible a_x interval of one lateral behaviour (an optional behaviour of the paper).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OptionalBehaviour {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Lowest admissible a_x of the interval, m/s².
    pub accel_min_mps2: f64,
    /// Highest admissible a_x of the interval, m/s².
    pub accel_max_mps2: f64,
}

/// The recommended candidate and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recommendation {
    /// Index into the assessment's candidates.
    pub index: usize,
    /// Whether the recommended candidate is admissible.
    pub admissible: bool,
    /// One sentence saying why this candidate.
    pub reason: String,
}

/// How much a candidate changes what the ego is doing: lateral rank, then |a_x - a_now|,
/// then a_x itself (the lower wins an exact tie).
fn change(c: &CandidateRisk, accel_now_mps2: f64) -> (u8, f64, f64) {
    let lateral = match c.lateral {
        Lateral::Keep => 0u8,
        Lateral::Left => 1,
        Lateral::Right => 2,
    };
    (lateral, (c.accel_mps2 - accel_now_mps2).abs(), c.accel_mps2)
}

fn least_change<'a>(
    candidates: impl Iterator<Item = (usize, &'a CandidateRisk)>,
    accel_now_mps2: f64,
) -> Option<usize> {
    candidates
        .min_by(|(_, a), (_, b)| {
            let (ra, rb) = (change(a, accel_now_mps2), change(b, accel_now_mps2));
            ra.0.cmp(&rb.0)
                .then(ra.1.total_cmp(&rb.1))
                .then(ra.2.total_cmp(&rb.2))
        })
        .map(|(k, _)| k)
}

/// The value the risk criterion compares (see the module docs).
fn criterion(c: &CandidateRisk, config: &RiskConfig) -> f64 {
    match (config.decision, config.risk_criterion) {
        (DecisionRule::MeanContact, _) | (_, RiskCriterion::Peak) => c.max_risk,
        (_, RiskCriterion::Mean) => c.mean_risk,
        (_, RiskCriterion::Rise) => c.risk_rise,
        (_, RiskCriterion::None) => 0.0,
    }
}

/// Whether `c` may be admitted before the risk criterion: contact-free under the most probable
/// prediction and, under the probability rule, a probability of contact within the limit.
fn eligible(c: &CandidateRisk, config: &RiskConfig) -> bool {
    c.first_contact_s.is_none()
        && match config.decision {
            DecisionRule::CollisionProbability => {
                // Probabilities are sums of weights: 1e-9 keeps an exact limit exact.
                c.collision_probability <= config.max_collision_probability + 1e-9
            }
            DecisionRule::MeanContact => true,
        }
}

/// Marks the admissible candidates (see the module docs); returns the lowest criterion value
/// among the eligible candidates (the reference of `admissible_rise`), if there is one.
pub(crate) fn mark_admissible(
    candidates: &mut [CandidateRisk],
    config: &RiskConfig,
) -> Option<f64> {
    let best = candidates
        .iter()
        .filter(|c| eligible(c, config))
        .map(|c| criterion(c, config))
        .min_by(f64::total_cmp);
    for c in candidates.iter_mut() {
        // Risks are computed in f32 arithmetic; 1e-6 keeps equal values equal.
        c.admissible = best.is_some_and(|best| {
            eligible(c, config) && criterion(c, config) <= best + config.admissible_rise + 1e-6
        });
    }
    best
}

/// The recommended candidate (see the module docs); `accel_now_mps2` is the ego's current
/// longitudinal acceleration. Index 0, not admissible, for an empty list.
pub fn recommend(
    candidates: &[CandidateRisk],
    accel_now_mps2: f64,
    config: &RiskConfig,
) -> Recommendation {
    let by_probability = config.decision == DecisionRule::CollisionProbability;
    if let Some(index) = least_change(
        candidates.iter().enumerate().filter(|(_, c)| c.admissible),
        accel_now_mps2,
    ) {
        let c = &candidates[index];
        let reason = if by_probability {
            format!(
                "admissible (P(contact) {:.3} <= {}, no contact under the most probable prediction, {} risk {:.3} within {} of the lowest); the admissible candidate that changes least",
                c.collision_probability,
                config.max_collision_probability,
                config.risk_criterion.name(),
                criterion(c, config),
                config.admissible_rise
            )
        } else {
            format!(
                "admissible (no contact within the horizon, peak risk {:.3} within {} of the lowest contact-free peak); the admissible candidate that changes least",
                c.max_risk, config.admissible_rise
            )
        };
        return Recommendation {
            index,
            admissible: true,
            reason,
        };
    }
    let mut pool: Vec<(usize, &CandidateRisk)> = candidates.iter().enumerate().collect();
    if by_probability {
        let lowest = |pool: &[(usize, &CandidateRisk)], p: fn(&CandidateRisk) -> f64| {
            pool.iter().map(|(_, c)| p(c)).fold(f64::INFINITY, f64::min)
        };
        let total = |c: &CandidateRisk| c.collision_probability;
        let answerable: fn(&CandidateRisk) -> f64 = match config.fallback_ranking {
            FallbackRanking::Lane => |c| match c.lateral {
                Lateral::Keep => c.collision_probability_ahead,
                Lateral::Left | Lateral::Right => c.collision_probability,
            },
            FallbackRanking::Ahead => |c| c.collision_probability_ahead,
        };
        let low = lowest(&pool, total);
        let margin = config.fallback_probability_margin.max(config.tie_tolerance);
        pool.retain(|(_, c)| c.collision_probability <= low + margin);
        let low = lowest(&pool, answerable);
        let tied = config
            .fallback_answerable_tolerance
            .max(config.tie_tolerance);
        pool.retain(|(_, c)| answerable(c) <= low + tied);
        let low = lowest(&pool, total);
        pool.retain(|(_, c)| c.collision_probability <= low + config.tie_tolerance);
    }
    let contact = |c: &CandidateRisk| c.first_contact_s.unwrap_or(f64::INFINITY);
    let latest = pool
        .iter()
        .map(|(_, c)| contact(c))
        .fold(f64::NEG_INFINITY, f64::max);
    pool.retain(|(_, c)| {
        let t = contact(c);
        t == latest || t >= latest - config.ttc_tolerance_s
    });
    let lowest = pool
        .iter()
        .map(|(_, c)| criterion(c, config))
        .fold(f64::INFINITY, f64::min);
    let index = least_change(
        pool.into_iter()
            .filter(|(_, c)| criterion(c, config) <= lowest + config.tie_tolerance),
        accel_now_mps2,
    )
    .unwrap_or(0);
    let reason = match candidates.get(index) {
        None => "no candidate".to_owned(),
        Some(c) => match (c.first_contact_s, c.first_contact_id) {
            (Some(0.0), Some(id)) => format!(
                "not admissible: the ego already overlaps vehicle {id} at t0 (TTC 0), so every candidate touches it"
            ),
            (Some(t), id) => format!(
                "not admissible: every candidate touches another vehicle within the horizon{}; this one's first contact comes latest, at {t:.2} s (vehicle {})",
                if by_probability {
                    format!(
                        " or has P(contact) above {}; this one has the lowest, {:.3}",
                        config.max_collision_probability, c.collision_probability
                    )
                } else {
                    String::new()
                },
                id.map_or_else(|| "?".to_owned(), |id| id.to_string())
            ),
            (None, _) if by_probability => format!(
                "not admissible: no candidate has P(contact) <= {} without a contact under the most probable prediction; this one has the lowest, {:.3}, and no contact under it",
                config.max_collision_probability, c.collision_probability
            ),
            (None, _) => "not admissible: no candidate was marked admissible".to_owned(),
        },
    };
    Recommendation {
        index,
        admissible: false,
        reason,
    }
}

/// The optional behaviours: per map (lateral behaviour), the contiguous runs of admissible
/// candidates on the a_x grid. `candidates` are map by map, a_x ascending within a map, as
/// in [`crate::Assessment`].
pub fn optional_behaviours(
    maps: &[RiskMap],
    candidates: &[CandidateRisk],
) -> Vec<OptionalBehaviour> {
    let mut out = Vec::new();
    let per_map = if maps.is_empty() {
        0
    } else {
        candidates.len() / maps.len()
    };
    for (m, map) in maps.iter().enumerate() {
        let row = candidates
            .get(m * per_map..(m + 1) * per_map)
            .unwrap_or(&[]);
        let mut run: Option<(f64, f64)> = None;
        for c in row {
            match (c.admissible, run) {
                (true, None) => run = Some((c.accel_mps2, c.accel_mps2)),
                (true, Some((lo, _))) => run = Some((lo, c.accel_mps2)),
                (false, Some((lo, hi))) => {
                    out.push(OptionalBehaviour {
                        lateral: map.lateral,
                        accel_min_mps2: lo,
                        accel_max_mps2: hi,
                    });
                    run = None;
                }
                (false, None) => {}
            }
        }
        if let Some((lo, hi)) = run {
            out.push(OptionalBehaviour {
                lateral: map.lateral,
                accel_min_mps2: lo,
                accel_max_mps2: hi,
            });
        }
    }
    out
}
