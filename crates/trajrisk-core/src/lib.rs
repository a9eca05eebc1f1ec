//! Shared vocabulary of trajrisk.
//!
//! Every crate downstream of the readers sees SI units in one road frame (see [`frame`]):
//! positions in metres, velocities in m/s, accelerations in m/s², times in seconds.
//! This crate holds the types that cross crate borders (vehicle states, per-step predictions:
//! a Gaussian, or a Student t on it, per step) and the metrics every evaluator must share, so that a baseline and a network
//! are scored by the same code.

pub mod frame;
pub mod kinematics;
pub mod law;
pub mod metrics;
pub mod mixture;
pub mod prediction;
pub mod protocol;
pub mod scene;
pub mod state;
pub mod track;

pub use law::Tail;
pub use metrics::{HorizonMetrics, MetricsAccumulator};
pub use prediction::{Gaussian2, Prediction};
pub use protocol::{ProtocolMismatch, TimeProtocol};
pub use state::{VehicleSize, VehicleState};
pub use track::{Carriageway, RecordedTrack, Recording};

#[cfg(test)]
pub(crate) mod test_rng;
