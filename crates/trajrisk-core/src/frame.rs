//! The road frame every crate downstream of the readers uses.
//!
//! One frame per carriageway (driving direction):
//! - `x` increases in the driving direction (longitudinal, metres),
//! - `y` increases to the left of the driving direction (lateral, metres),
//! - positions are the centre of the vehicle's bounding box,
//! - velocities and accelerations are the time derivatives of those positions.
//!
//! "Left" and "right" always mean left and right as seen by a driver of that carriageway, and
//! lane index 0 is the leftmost lane (the fast lane on right-hand-traffic highways).
//!
//! The sample cache stores features in an *OV-centred* frame: the road frame translated so that
//! the target vehicle (OV) is at the origin at t0. No rotation is applied: the road frame's axes
//! are kept, so `x` stays the road's longitudinal axis.

/// Sampling interval of the paper's protocol (0.2 s), in seconds.
pub const PAPER_STEP_S: f64 = 0.2;
