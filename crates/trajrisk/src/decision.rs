//! The decision of a risk assessment as it leaves the program (`risk --json`, the `risk`
//! section of `assess --json`, the reports): typed, plain serde structs.

use serde::Serialize;
use trajrisk_risk::{
    Assessment, DecisionRule, Lateral, OptionalBehaviour, RiskConfig, RiskCriterion,
};

/// The recommended candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecommendedJson {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Longitudinal acceleration a_x, m/s².
    pub accel_mps2: f64,
    /// Its maximum risk over the horizon.
    pub max_risk: f64,
    /// Whether the decision rule admits it.
    pub admissible: bool,
    /// Why it was chosen.
    pub reason: String,
    /// Its first contact under the most probable prediction, s since t0 (only when it is not
    /// contact-free).
    pub first_contact_s: Option<f64>,
    /// Its probability of contact within the horizon (over modes and draws).
    pub collision_probability: f64,
    /// The same, with the vehicles ahead of the ego at t0 only.
    pub collision_probability_ahead: f64,
}

/// The decision: the recommendation, the optional behaviours and who was in the union.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecisionJson {
    /// The recommended candidate.
    pub recommended: RecommendedJson,
    /// Per lateral behaviour, the admissible a_x intervals (the paper's optional behaviours).
    pub optional: Vec<OptionalBehaviour>,
    /// The rule that made the decision (`[risk] decision`).
    pub decision: DecisionRule,
    /// Its limit on the probability of contact (`[risk] max_collision_probability`).
    pub max_collision_probability: f64,
    /// What the risk criterion compares (`[risk] risk_criterion`).
    pub risk_criterion: RiskCriterion,
    /// The risk criterion's tolerance (`[risk] admissible_rise`).
    pub admissible_rise: f64,
    /// The criterion's reference: its lowest value among the candidates it was applied to.
    pub criterion_reference: Option<f64>,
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
                collision_probability: r.collision_probability,
                collision_probability_ahead: r.collision_probability_ahead,
            },
            optional: result.optional.clone(),
            decision: config.decision,
            max_collision_probability: config.max_collision_probability,
            risk_criterion: config.risk_criterion,
            admissible_rise: config.admissible_rise,
            criterion_reference: result.criterion_reference,
            in_union: result.in_union.clone(),
            out_of_reach: result.out_of_reach.clone(),
        }
    }
}
