//! The decision, as the paper reads its maps (section VI): the set of acceptable behaviours,
//! and the one of them that changes least.
//!
//! - A candidate is *admissible* when its box touches nobody within the horizon and its peak
//!   union risk max_t Risk(t) is at most `admissible_rise` above the lowest peak of any
//!   contact-free candidate. The reference is the best available, not Risk(t0): in a cut-in
//!   the risk rises whatever the ego does (the other car moves into its lane), and what the
//!   map should say is which behaviours make it rise more than the best one does. Whenever a
//!   contact-free candidate exists, at least one candidate is admissible.
//! - The *optional behaviours*: per lateral behaviour, the a_x intervals of admissible
//!   candidates (contiguous runs on the a_x grid).
//! - The *recommended* candidate: the admissible one that changes least from what the ego is
//!   doing: keep the lane before changing it (keep, then left, then right), then the a_x
//!   nearest the ego's current acceleration (on an exact tie, the lower a_x). When none is
//!   admissible: the candidate whose first contact comes latest (a contact-free candidate
//!   counts as latest; contacts within `ttc_tolerance_s` tie), then the lowest maximum risk
//!   (within `tie_tolerance`), then the least change; flagged as not admissible, with the
//!   reason.

use serde::Serialize;

use crate::candidate::Lateral;
use crate::config::RiskConfig;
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

/// The recommended candidate (see the module docs); `accel_now_mps2` is the ego's current
/// longitudinal acceleration. Index 0, not admissible, for an empty list.
pub fn recommend(
    candidates: &[CandidateRisk],
    accel_now_mps2: f64,
    config: &RiskConfig,
) -> Recommendation {
    if let Some(index) = least_change(
        candidates.iter().enumerate().filter(|(_, c)| c.admissible),
        accel_now_mps2,
    ) {
        let c = &candidates[index];
        return Recommendation {
            index,
            admissible: true,
            reason: format!(
                "admissible (no contact within the horizon, peak risk {:.3} within {} of the lowest contact-free peak); the admissible candidate that changes least",
                c.max_risk, config.admissible_rise
            ),
        };
    }
    let contact = |c: &CandidateRisk| c.first_contact_s.unwrap_or(f64::INFINITY);
    let latest = candidates
        .iter()
        .map(contact)
        .fold(f64::NEG_INFINITY, f64::max);
    let late: Vec<(usize, &CandidateRisk)> = candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            let t = contact(c);
            t == latest || t >= latest - config.ttc_tolerance_s
        })
        .collect();
    let lowest = late
        .iter()
        .map(|(_, c)| c.max_risk)
        .fold(f64::INFINITY, f64::min);
    let index = least_change(
        late.into_iter()
            .filter(|(_, c)| c.max_risk <= lowest + config.tie_tolerance),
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
                "not admissible: every candidate touches another vehicle within the horizon; this one's first contact comes latest, at {t:.2} s (vehicle {})",
                id.map_or_else(|| "?".to_owned(), |id| id.to_string())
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
