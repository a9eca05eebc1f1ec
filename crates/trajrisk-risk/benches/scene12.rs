//! The benchmark scene, shared with the integration tests: a three-lane carriageway (lane
//! centres 2, 6 and 10 m), the ego in the middle lane at 30 m/s, and 12 other vehicles with
//! 5 s of predictions at 0.2 s, one of them cutting in from the left lane.

use trajrisk_core::VehicleState;
use trajrisk_core::scene::{Scene, SceneEgo, SceneVehicle};

/// `(x_m, y_m, vx_mps, ax_mps2, target_y_m)` of the other vehicles at t0 (also the `sampled`
/// bench's workload).
pub const OTHERS: [(f64, f64, f64, f64, f64); 12] = [
    (-60.0, 10.0, 34.0, 0.2, 10.0),
    (-25.0, 10.0, 33.0, 0.0, 10.0),
    (20.0, 10.0, 32.0, -0.1, 10.0),
    (70.0, 10.0, 31.0, 0.0, 10.0),
    (-40.0, 6.0, 31.0, 0.3, 6.0),
    (35.0, 6.0, 27.0, -0.5, 6.0),
    (90.0, 6.0, 28.0, 0.0, 6.0),
    (-50.0, 2.0, 26.0, 0.0, 2.0),
    (-10.0, 2.0, 25.0, 0.1, 2.0),
    (25.0, 2.0, 24.0, 0.0, 2.0),
    (60.0, 2.0, 25.0, -0.2, 2.0),
    (15.0, 10.0, 29.0, 0.0, 6.0),
];

/// The lane-adjacency slot of each vehicle around the ego (as `trajrisk_data::neighbours`
/// would fill them; vehicles 1, 4 and 8 are in none).
const SLOTS: [Option<&str>; 12] = [
    None,
    Some("lb"),
    Some("lff"),
    None,
    Some("eb"),
    Some("ef"),
    Some("eff"),
    None,
    Some("rb"),
    Some("rf"),
    Some("rff"),
    Some("lf"),
];

/// The 12-vehicle scene (horizon 5 s, predictions every 0.2 s).
pub fn scene12() -> Scene {
    let dt = 0.2;
    let n = 25;
    let others = OTHERS
        .iter()
        .enumerate()
        .map(|(i, &(x, y, vx, ax, target_y))| {
            let predicted = (1..=n)
                .map(|k| {
                    let t = dt * k as f64;
                    // Lateral move over the first 3 s with a smooth (cosine) profile.
                    let s = (t / 3.0).min(1.0);
                    let lat = y + (target_y - y) * 0.5 * (1.0 - (std::f64::consts::PI * s).cos());
                    [x + vx * t + 0.5 * ax * t * t, lat]
                })
                .collect();
            SceneVehicle {
                id: i as u64 + 1,
                state: VehicleState {
                    x_m: x,
                    y_m: y,
                    vx_mps: vx,
                    vy_mps: 0.0,
                    ax_mps2: ax,
                    ay_mps2: 0.0,
                },
                length_m: Some(5.21),
                width_m: Some(2.04),
                slot: SLOTS[i].map(str::to_owned),
                predicted: Some(predicted),
                modes: None,
            }
        })
        .collect();
    Scene {
        horizon_s: 5.0,
        step_s: dt,
        lanes_y_m: Some(vec![2.0, 6.0, 10.0]),
        ego: SceneEgo {
            state: VehicleState {
                y_m: 6.0,
                vx_mps: 30.0,
                ..VehicleState::default()
            },
            length_m: Some(5.21),
            width_m: Some(2.04),
        },
        others,
    }
}
