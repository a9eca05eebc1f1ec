//! Physical extrapolations from the state at t0: the baselines every learned model must beat,
//! and a prior a model may predict residuals from.

use crate::state::VehicleState;

/// Constant-velocity positions at `t0 + k step_s`, k = 1..=n_steps.
///
/// ```
/// use trajrisk_core::{VehicleState, kinematics::constant_velocity};
/// let s = VehicleState { vx_mps: 10.0, ..Default::default() };
/// assert_eq!(constant_velocity(&s, 0.5, 2), vec![[5.0, 0.0], [10.0, 0.0]]);
/// ```
pub fn constant_velocity(state: &VehicleState, step_s: f64, n_steps: usize) -> Vec<[f64; 2]> {
    (1..=n_steps)
        .map(|k| {
            let t = k as f64 * step_s;
            [state.x_m + state.vx_mps * t, state.y_m + state.vy_mps * t]
        })
        .collect()
}

/// Constant-acceleration positions at `t0 + k step_s`, k = 1..=n_steps.
pub fn constant_acceleration(state: &VehicleState, step_s: f64, n_steps: usize) -> Vec<[f64; 2]> {
    (1..=n_steps)
        .map(|k| {
            let t = k as f64 * step_s;
            [
                state.x_m + state.vx_mps * t + 0.5 * state.ax_mps2 * t * t,
                state.y_m + state.vy_mps * t + 0.5 * state.ay_mps2 * t * t,
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_acceleration_matches_closed_form() {
        let s = VehicleState {
            x_m: 1.0,
            y_m: 2.0,
            vx_mps: 3.0,
            vy_mps: -1.0,
            ax_mps2: 2.0,
            ay_mps2: 0.5,
        };
        let p = constant_acceleration(&s, 0.2, 25);
        let t = 5.0;
        assert!((p[24][0] - (1.0 + 3.0 * t + t * t)).abs() < 1e-12);
        assert!((p[24][1] - (2.0 - t + 0.25 * t * t)).abs() < 1e-12);
        let cv = constant_velocity(&s, 0.2, 25);
        assert!((cv[4][0] - 4.0).abs() < 1e-12);
    }
}
