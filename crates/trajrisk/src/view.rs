//! The results as they leave the program: typed serde views, one per result, written by the
//! command line's `--json` and files and read by the same names from Python.
//!
//! - [`AssessJson`]: one recorded scene predicted and assessed (`assess`, the demo's scenes);
//! - [`DecisionJson`]: the decision of any assessment (`risk`,
//!   the `risk` section of `assess`).

use serde::Serialize;
use trajrisk_risk::Lateral;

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

/// One ego candidate, in both modes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateJson {
    /// Lateral behaviour.
    pub lateral: Lateral,
    /// Longitudinal acceleration, m/s².
    pub accel_mps2: f64,
    /// Peak risk over the horizon (mean mode).
    pub max_risk: f64,
    /// Whether it is admissible.
    pub admissible: bool,
    /// First contact, s since t0.
    pub first_contact_s: Option<f64>,
    /// Peak of the expected risk (uncertainty-aware mode).
    pub max_expected_risk: Option<f64>,
    /// Expected peak risk.
    pub expected_max_risk: Option<f64>,
    /// Probability of a contact.
    pub collision_probability: Option<f64>,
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
