//! The results as they leave the program: typed serde views, one per result, written by the
//! command line's `--json` and files and read by the same names from Python.
//!
//! - [`AssessJson`]: one recorded scene predicted and assessed (`assess`, the demo's scenes);
//! - [`DecisionJson`]: the decision of any assessment (`risk`,
//!   the `risk` section of `assess`);
//! - [`CandidateJson`]: one ego candidate of any assessment (`risk`, `assess`, Python).

use serde::Serialize;
use trajrisk_risk::{
    Assessment, CandidateRisk, Lateral, Longitudinal, UncertainAssessment, UncertainCandidate,
};

use crate::decision::DecisionJson;

/// The `--json` object of `assess` (also written next to the figure).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AssessJson {
    /// Recording id.
    pub recording: i64,
    /// Vehicle id of the ego.
    pub ego_id: i64,
    /// Native frame of t0.
    pub frame: i64,
    /// The model that predicted (run directory or `models/NAME`).
    pub model: String,
    /// The other vehicles of the scene.
    pub vehicles: Vec<VehicleJson>,
    /// The risk assessment.
    pub risk: RiskJson,
    /// Path of the PNG figure.
    pub figure: String,
    /// Wall-clock times.
    pub timing_ms: TimingJson,
}

/// One other vehicle: how it was predicted and how far the prediction was off.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleJson {
    /// Vehicle id.
    pub id: i64,
    /// `model`, or `constant_velocity` for a vehicle without a full history.
    pub predicted_by: &'static str,
    /// Largest longitudinal error of the predicted mean over the horizon against the ground
    /// truth, m (none without prediction or truth).
    pub max_long_error_m: Option<f64>,
    /// Largest lateral error, m.
    pub max_lat_error_m: Option<f64>,
}

/// The `risk` section: the decision, then every candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RiskJson {
    /// Recommendation, optional behaviours, the union's members.
    #[serde(flatten)]
    pub decision: DecisionJson,
    /// Trajectories drawn per vehicle in the uncertainty-aware mode (0: mean mode only).
    pub samples: usize,
    /// Every ego candidate.
    pub candidates: Vec<CandidateJson>,
}

/// One ego candidate as it leaves the program (`risk --json`, `assess --json`, Python), in
/// both modes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateJson {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Lane centre it ends in, m.
    pub target_y_m: f64,
    /// Longitudinal acceleration, m/s².
    pub accel_mps2: f64,
    /// Longitudinal class of a_x.
    pub longitudinal: Longitudinal,
    /// Peak risk over the horizon (over the modes, weighted by probability).
    pub max_risk: f64,
    /// How far the risk rises above Risk(t0).
    pub risk_rise: f64,
    /// The risk averaged over the horizon.
    pub mean_risk: f64,
    /// Whether the decision rule admits it.
    pub admissible: bool,
    /// First contact under the most probable prediction, s since t0.
    pub first_contact_s: Option<f64>,
    /// The vehicle of that first contact.
    pub first_contact_id: Option<u64>,
    /// Probability of a contact within the horizon: over the modes and, in the
    /// uncertainty-aware mode, the draws; 0 or 1 without either.
    pub collision_probability: f64,
    /// The same, with the vehicles ahead of the ego at t0 only.
    pub collision_probability_ahead: f64,
    /// Peak of the expected risk (uncertainty-aware mode).
    pub max_expected_risk: Option<f64>,
    /// Expected peak risk (uncertainty-aware mode).
    pub expected_max_risk: Option<f64>,
    /// Per vehicle in the union, under the most probable prediction.
    pub vehicles: Vec<VehicleRiskJson>,
}

/// What one candidate risks with one vehicle, under the most probable prediction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleRiskJson {
    /// The vehicle's scene id.
    pub id: u64,
    /// TTC of eq. 17 (the horizon when they do not touch), s.
    pub ttc_s: f64,
    /// Whether the boxes touch within the horizon.
    pub collides: bool,
    /// Smallest box distance over the time grid, m.
    pub min_distance_m: f64,
}

impl CandidateJson {
    /// The view of `c`, with its uncertainty-aware summary `u` when there is one.
    pub fn new(c: &CandidateRisk, u: Option<&UncertainCandidate>) -> Self {
        Self {
            lateral: c.lateral,
            target_y_m: c.target_y_m,
            accel_mps2: c.accel_mps2,
            longitudinal: c.longitudinal,
            max_risk: c.max_risk,
            risk_rise: c.risk_rise,
            mean_risk: c.mean_risk,
            admissible: c.admissible,
            first_contact_s: c.first_contact_s,
            first_contact_id: c.first_contact_id,
            collision_probability: c.collision_probability,
            collision_probability_ahead: c.collision_probability_ahead,
            max_expected_risk: u.map(|u| u.max_expected_risk),
            expected_max_risk: u.map(|u| u.expected_max_risk),
            vehicles: c
                .vehicles
                .iter()
                .map(|v| VehicleRiskJson {
                    id: v.id,
                    ttc_s: v.ttc_s,
                    collides: v.collides,
                    min_distance_m: v.min_distance_m,
                })
                .collect(),
        }
    }

    /// Every candidate of `mean`, with `uncertain`'s summaries when given.
    pub fn all(mean: &Assessment, uncertain: Option<&UncertainAssessment>) -> Vec<Self> {
        mean.candidates
            .iter()
            .enumerate()
            .map(|(i, c)| Self::new(c, uncertain.and_then(|u| u.candidates.get(i))))
            .collect()
    }
}

/// Wall-clock times of one assessment, ms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingJson {
    /// Batched prediction of the other vehicles.
    pub predict: f64,
    /// Mean-mode risk maps.
    pub risk_mean: f64,
    /// Uncertainty-aware risk.
    pub risk_uncertain: f64,
}
