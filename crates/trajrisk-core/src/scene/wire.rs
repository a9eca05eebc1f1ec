//! The scene file's spelling of a vehicle: the six state fields side by side with the box size
//! (`{"x_m": ..., "vx_mps": ..., "length_m": ...}`), unknown fields refused. The Rust types
//! hold the state as one [`VehicleState`]; serde's `flatten` cannot be combined with
//! `deny_unknown_fields`, so the file shape is written out here once and converted.

use serde::{Deserialize, Serialize};

use super::{SceneEgo, SceneMode, SceneVehicle};
use crate::state::VehicleState;

#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Ego {
    x_m: f64,
    y_m: f64,
    vx_mps: f64,
    vy_mps: f64,
    ax_mps2: f64,
    ay_mps2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    length_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    width_m: Option<f64>,
}

#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Vehicle {
    id: u64,
    x_m: f64,
    y_m: f64,
    vx_mps: f64,
    vy_mps: f64,
    ax_mps2: f64,
    ay_mps2: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    length_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    width_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    slot: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    predicted: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    modes: Option<Vec<SceneMode>>,
}

impl From<Ego> for SceneEgo {
    fn from(e: Ego) -> Self {
        Self {
            state: VehicleState::from_array([
                e.x_m, e.y_m, e.vx_mps, e.vy_mps, e.ax_mps2, e.ay_mps2,
            ]),
            length_m: e.length_m,
            width_m: e.width_m,
        }
    }
}

impl From<SceneEgo> for Ego {
    fn from(e: SceneEgo) -> Self {
        let [x_m, y_m, vx_mps, vy_mps, ax_mps2, ay_mps2] = e.state.to_array();
        Self {
            x_m,
            y_m,
            vx_mps,
            vy_mps,
            ax_mps2,
            ay_mps2,
            length_m: e.length_m,
            width_m: e.width_m,
        }
    }
}

impl From<Vehicle> for SceneVehicle {
    fn from(v: Vehicle) -> Self {
        Self {
            id: v.id,
            state: VehicleState::from_array([
                v.x_m, v.y_m, v.vx_mps, v.vy_mps, v.ax_mps2, v.ay_mps2,
            ]),
            length_m: v.length_m,
            width_m: v.width_m,
            slot: v.slot,
            predicted: v.predicted,
            modes: v.modes,
        }
    }
}

impl From<SceneVehicle> for Vehicle {
    fn from(v: SceneVehicle) -> Self {
        let [x_m, y_m, vx_mps, vy_mps, ax_mps2, ay_mps2] = v.state.to_array();
        Self {
            id: v.id,
            x_m,
            y_m,
            vx_mps,
            vy_mps,
            ax_mps2,
            ay_mps2,
            length_m: v.length_m,
            width_m: v.width_m,
            slot: v.slot,
            predicted: v.predicted,
            modes: v.modes,
        }
    }
}
