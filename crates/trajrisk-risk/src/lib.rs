//! Predictive collision risk between an ego vehicle and the vehicles around it (paper
//! section V): ego candidate trajectories, continuous-time motion of the others, oriented
//! boxes, continuous TTC, distance margins, the risk of eq. 20 with its union (eq. 21), and
//! risk maps over (t, a_x) per lateral behaviour.
//!
//! No ML and no file I/O: a [`Scene`](trajrisk_core::scene::Scene) carries the other vehicles'
//! predicted positions from any predictor, and [`assess`] returns plain data.
//!
//! Times are in seconds since t0, positions in metres in the road frame of
//! [`trajrisk_core::frame`] (x along the driving direction, y to the left).
//!
//! MDM: the paper's eq. 19 (minimum over the four axes of the projected gap) is zero as soon as
//! the boxes' projections overlap on any one axis, e.g. for two cars side by side in adjacent
//! lanes, so it is not a distance. This crate reports instead the true Euclidean distance
//! between the boxes ([`obb::distance_obb_obb`], 0 when they intersect), and uses as
//! MDM_x(t), MDM_y(t) in eq. 20 the gaps between the boxes' projections on the ego's own
//! heading and lateral axes (0 where they overlap, [`obb::margins_obb_obb`]).
//!
//! No-contact TTC: eq. 17 gives a pair that never touches TTC = t_f, so eq. 20 gives it a
//! temporal bump w_TTC exp(-t_f²/(2σ1²)) peaking at t_f (about 0.03 with Table IV) however far
//! away the vehicle is; summed over a dozen such vehicles by eq. 21 it decides where the
//! maximum risk lies. By default such a pair has no temporal term
//! ([`config::NoContactTtc::None`]); `no_contact_ttc = "horizon"` restores the literal reading.
//!
//! The union of eq. 21 runs over the vehicles a scene marks with a lane-adjacency slot and over
//! every other vehicle that some candidate could reach ([`reach`]); the rest are reported in
//! [`Assessment::out_of_reach`]. The decision is in [`decision`].
//!
//! Accuracy: every risk value (maps, per-candidate peaks and rises, expected maps, their peaks,
//! E[max_t Risk]) is within 1e-6 absolute of eq. 20/21 evaluated exactly in f64 (in practice
//! within 5e-7; the per-sample arithmetic runs in single precision, with fused multiply-adds
//! where the CPU has them). TTCs and contacts are those of the continuous search from t0 on
//! every pair, minimum distances are within 1e-6 relative of the smallest box distance over
//! the grid samples, collision probabilities are exact fractions of touching draws. The
//! integration test `oracle` checks all of it against a direct evaluation on random scenes.

pub mod assessment;
pub mod candidate;
pub mod config;
pub mod decision;
pub(crate) mod kernel;
pub(crate) mod min_distance;
pub mod obb;
pub mod reach;
pub mod risk;
pub mod sampled;
pub mod spline;
pub mod track;
pub mod ttc;
pub mod uncertain;

pub use assessment::{
    Assessment, CandidateRisk, Draws, ExpectedAssessment, RiskMap, VehicleRisk, assess,
    assess_draws, assess_expected,
};
pub use candidate::{Lateral, Longitudinal};
pub use config::{
    ConfigError, DecisionRule, FallbackRanking, NoContactTtc, RiskConfig, RiskCriterion,
};
pub use decision::{OptionalBehaviour, Recommendation};
pub use uncertain::{
    UncertainAssessment, UncertainCandidate, assess_uncertain, decide_uncertain, mode_draws,
};

/// Why an assessment could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiskError {
    /// The configuration is out of range.
    #[error("invalid risk configuration")]
    Config(#[from] ConfigError),
    /// The scene is malformed.
    #[error("invalid scene")]
    Scene(#[from] trajrisk_core::scene::SceneError),
    /// Sampled scenes differ from the scene in more than the other vehicles' predictions.
    #[error("a sampled scene differs from the scene in more than the other vehicles' predictions")]
    Samples,
}
