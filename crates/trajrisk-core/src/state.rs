//! Kinematic state and size of one vehicle in the road frame.

use serde::{Deserialize, Serialize};

/// Kinematic state of a vehicle's box centre in the road frame (see [`crate::frame`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VehicleState {
    /// Longitudinal position, m.
    pub x_m: f64,
    /// Lateral position (left positive), m.
    pub y_m: f64,
    /// Longitudinal velocity, m/s.
    pub vx_mps: f64,
    /// Lateral velocity, m/s.
    pub vy_mps: f64,
    /// Longitudinal acceleration, m/s².
    pub ax_mps2: f64,
    /// Lateral acceleration, m/s².
    pub ay_mps2: f64,
}

impl VehicleState {
    /// The six features in the paper's order (x, y, vx, vy, ax, ay).
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.x_m,
            self.y_m,
            self.vx_mps,
            self.vy_mps,
            self.ax_mps2,
            self.ay_mps2,
        ]
    }

    /// Builds a state from the six features in the paper's order.
    pub fn from_array(a: [f64; 6]) -> Self {
        Self {
            x_m: a[0],
            y_m: a[1],
            vx_mps: a[2],
            vy_mps: a[3],
            ax_mps2: a[4],
            ay_mps2: a[5],
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Footprint of a vehicle's bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleSize {
    /// Length along the vehicle's heading, m.
    pub length_m: f64,
    /// Width across the vehicle's heading, m.
    pub width_m: f64,
}

impl Default for VehicleSize {
    /// The paper's passenger car (Table IV): 5.21 m x 2.04 m.
    fn default() -> Self {
        Self {
            length_m: 5.21,
            width_m: 2.04,
        }
    }
}
