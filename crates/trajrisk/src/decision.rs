//! The decision of a risk assessment as it leaves the program (`risk --json`, the `risk`
//! section of `assess --json`, the reports): typed, plain serde structs.

use serde::Serialize;
use trajrisk_risk::{Assessment, Lateral, OptionalBehaviour, RiskConfig};

/// The recommended candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecommendedJson {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Longitudinal acceleration a_x, m/s².
    pub accel_mps2: f64,
    /// Its maximum risk over the horizon.
    pub max_risk: f64,
    /// Whether it is admissible (no contact, peak within `admissible_rise` of the best).
    pub admissible: bool,
    /// Why it was chosen.
    pub reason: String,
    /// Its first contact, s since t0 (only when it is not contact-free).
    pub first_contact_s: Option<f64>,
}

/// The decision: the recommendation, the optional behaviours and who was in the union.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecisionJson {
    /// The recommended candidate.
    pub recommended: RecommendedJson,
    /// Per lateral behaviour, the admissible a_x intervals (the paper's optional behaviours).
    pub optional: Vec<OptionalBehaviour>,
    /// The admissibility criterion's tolerance (`[risk] admissible_rise`).
    pub admissible_rise: f64,
    /// The lowest peak risk of a contact-free candidate, the criterion's reference.
    pub lowest_peak_risk: Option<f64>,
    /// Scene ids of the vehicles in the union of eq. 21.
    pub in_union: Vec<u64>,
    /// Scene ids of the vehicles out of every candidate's reach (left out of the union).
    pub out_of_reach: Vec<u64>,
}

impl DecisionJson {
    /// From an assessment made with `config`.
    pub fn new(result: &Assessment, config: &RiskConfig) -> Self {
        let r = result.recommended();
        Self {
            recommended: RecommendedJson {
                lateral: r.lateral,
                accel_mps2: r.accel_mps2,
                max_risk: r.max_risk,
                admissible: result.recommendation.admissible,
                reason: result.recommendation.reason.clone(),
                first_contact_s: r.first_contact_s,
            },
            optional: result.optional.clone(),
            admissible_rise: config.admissible_rise,
            lowest_peak_risk: result.lowest_peak_risk,
            in_union: result.in_union.clone(),
            out_of_reach: result.out_of_reach.clone(),
        }
    }
}
