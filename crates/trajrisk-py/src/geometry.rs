//! `trajrisk.ttc`: continuous TTC and minimum box distance of arbitrary sampled trajectories
//! (`trajrisk_risk::sampled`).

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use trajrisk_risk::sampled::{ROW_LEN, SampledError, SampledTrajectory, contacts_sampled};
use trajrisk_risk::ttc::TtcParams;

use crate::arrays::{f64_array, positive, shape_error};
use crate::compute;

/// A float64 numpy array of any shape.
type F64Array<'py> = Bound<'py, PyArrayDyn<f64>>;

const EGO_SHAPE: &str = "[T, 5] or [C, T, 5] (x_m, y_m, heading_rad, length_m, width_m)";
const OTHERS_SHAPE: &str = "[M, T, 5] (x_m, y_m, heading_rad, length_m, width_m)";

/// Continuous time to collision and minimum distance of oriented boxes on sampled
/// trajectories.
///
/// ego: float array [T, 5] (or [C, T, 5] for C ego candidates at once), rows
///     (x_m, y_m, heading_rad, length_m, width_m) at times 0, step_s, ..., (T-1) step_s.
/// others: float array [M, T, 5], the other vehicles at the same times.
/// step_s: time step of the samples, s.
/// tolerance_s: a reported contact is at most this much later than the first one, s.
///
/// Between samples a box moves at constant velocity and turns at a constant rate (the
/// heading along the smaller rotation of the box). Sizes must be constant per vehicle.
///
/// Returns (ttc_s, min_distance_m), float arrays [M] (or [C, M]): the first instant the
/// boxes touch, s since the first sample (inf when they do not touch within (T-1) step_s), and
/// the smallest distance between the boxes over the samples, m (0 when they touch).
#[pyfunction]
#[pyo3(signature = (ego, others, step_s, *, tolerance_s = 1e-3))]
pub fn ttc<'py>(
    py: Python<'py>,
    ego: &Bound<'py, PyAny>,
    others: &Bound<'py, PyAny>,
    step_s: f64,
    tolerance_s: f64,
) -> PyResult<(F64Array<'py>, F64Array<'py>)> {
    let step_s = positive(step_s, "step_s", "s")?;
    let tolerance_s = positive(tolerance_s, "tolerance_s", "s")?;
    // Below the tolerance the search probes one tolerance ahead: bounded below so that a
    // call cannot be made to probe forever.
    if !(1e-6..=step_s).contains(&tolerance_s) {
        return Err(PyValueError::new_err(format!(
            "tolerance_s = {tolerance_s} s (must be between 1e-6 s and step_s = {step_s} s)"
        )));
    }
    let ego = f64_array(ego, "ego")?;
    let others = f64_array(others, "others")?;
    let (batched, n_ego, steps) = match ego.shape[..] {
        [t, ROW_LEN] => (false, 1, t),
        [c, t, ROW_LEN] => (true, c, t),
        _ => return Err(shape_error("ego", EGO_SHAPE, &ego.shape)),
    };
    let n_others = match others.shape[..] {
        [m, t, ROW_LEN] if t == steps => m,
        [_, t, ROW_LEN] => {
            return Err(PyValueError::new_err(format!(
                "others: {t} time steps, ego has {steps} (trajectories must share their times)"
            )));
        }
        _ => return Err(shape_error("others", OTHERS_SHAPE, &others.shape)),
    };
    if steps < 2 {
        return Err(PyValueError::new_err(format!(
            "ego: needs at least 2 time steps, got {steps}"
        )));
    }
    let params = TtcParams {
        tolerance_s,
        ..TtcParams::default()
    };
    let contacts = compute(py, move || -> Result<_, String> {
        let rows = steps * ROW_LEN;
        let build = |data: &[f64], name: &str, indexed: bool| {
            data.chunks_exact(rows)
                .enumerate()
                .map(|(k, r)| {
                    SampledTrajectory::from_rows(r, step_s).map_err(|e: SampledError| {
                        if indexed {
                            format!("{name}[{k}]: {e}")
                        } else {
                            format!("{name}: {e}")
                        }
                    })
                })
                .collect::<Result<Vec<_>, String>>()
        };
        let egos = build(&ego.data, "ego", batched)?;
        let others = build(&others.data, "others", true)?;
        contacts_sampled(&egos, &others, &params).map_err(|e| e.to_string())
    })?
    .map_err(PyValueError::new_err)?;
    let ttc_s: Vec<f64> = contacts
        .iter()
        .map(|c| c.ttc_s.unwrap_or(f64::INFINITY))
        .collect();
    let dist_m: Vec<f64> = contacts.iter().map(|c| c.min_distance_m).collect();
    let shape: Vec<usize> = if batched {
        vec![n_ego, n_others]
    } else {
        vec![n_others]
    };
    let to_array = |v: Vec<f64>| -> PyResult<F64Array<'py>> {
        let a = v.into_pyarray(py);
        a.reshape(shape.clone())
    };
    Ok((to_array(ttc_s)?, to_array(dist_m)?))
}
