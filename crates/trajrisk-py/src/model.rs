//! `trajrisk.Predictor`: a trained CSP-GAN-LSTM (by default the shipped model) predicting
//! arrays in the cache layout, or every vehicle around an ego in a recorded scene.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use trajrisk::pipeline::{SceneOptions, predict_scene};
use trajrisk::runs::ModelSource;
use trajrisk_core::Prediction;
use trajrisk_model::config::{OV_RAW_FEATURES, SV_RAW_FEATURES, SV_SLOTS};
use trajrisk_model::inputs::SampleArrays;

use crate::arrays::{f32_array, shape_str};
use crate::data::Recording;
use crate::{Error, chain, compute, lib_error};

/// Columns of a prediction row.
const PREDICTION_COLUMNS: usize = 5;

/// A trained model ready to predict.
///
/// run_dir: a `trajrisk train` run directory; None for the model shipped with trajrisk
///     (models/csp-gan-lstm-highd-sim, embedded in the module, so found wherever it runs).
/// max_batch: targets per batched call.
#[pyclass(frozen, module = "trajrisk")]
#[derive(Debug)]
pub struct Predictor {
    inner: Mutex<trajrisk_model::predictor::Predictor>,
    /// The run directory, or `models/NAME` of the shipped model.
    label: String,
}

/// Predictions as a float64 array [N, F, 5] of (mu_x_m, mu_y_m, sigma_x_m, sigma_y_m, rho).
fn prediction_array<'py>(
    py: Python<'py>,
    predictions: &[Prediction],
    future_len: usize,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let mut flat = Vec::with_capacity(predictions.len() * future_len * PREDICTION_COLUMNS);
    for p in predictions {
        for g in &p.steps {
            flat.extend([g.mu_x_m, g.mu_y_m, g.sigma_x_m, g.sigma_y_m, g.rho]);
        }
    }
    flat.into_pyarray(py)
        .reshape(vec![predictions.len(), future_len, PREDICTION_COLUMNS])
}

#[pymethods]
impl Predictor {
    #[new]
    #[pyo3(signature = (run_dir = None, *, max_batch = 256))]
    fn new(py: Python<'_>, run_dir: Option<PathBuf>, max_batch: usize) -> PyResult<Self> {
        if max_batch == 0 {
            return Err(PyValueError::new_err("max_batch = 0 (must be at least 1)"));
        }
        let source = ModelSource::from_arg(run_dir.as_deref());
        let label = source.label();
        let inner =
            compute(py, move || source.predictor(max_batch))?.map_err(|e| lib_error(e.as_ref()))?;
        Ok(Self {
            inner: Mutex::new(inner),
            label,
        })
    }

    /// The run directory the model was loaded from, or models/NAME for the shipped model
    /// (embedded in the module).
    #[getter]
    fn run_dir(&self) -> String {
        self.label.clone()
    }

    /// The model's time protocol: dict of step_s, history_len (t0 included), future_len.
    #[getter]
    fn protocol<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.lock()?.config.model.protocol();
        let d = PyDict::new(py);
        d.set_item("step_s", p.step_s)?;
        d.set_item("history_len", p.history_len)?;
        d.set_item("future_len", p.future_len)?;
        Ok(d)
    }

    /// Degrees of freedom of each future step's law as a float64 array [F]: a Student t's
    /// where the run is calibrated to one, inf where the step is Gaussian (the sigmas of
    /// `predict` are then the t's scales, not standard deviations).
    #[getter]
    fn dof<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let p = self.lock()?;
        let f = p.config.model.future_len;
        let dof: Vec<f64> = (0..f)
            .map(|k| p.calibration().map_or(f64::INFINITY, |c| c.tail(k).dof()))
            .collect();
        dof.into_pyarray(py).reshape(vec![f])
    }

    /// Predicts every sample of arrays in the cache layout (see load_cache):
    /// ov_hist [N, H, 6], sv_hist [N, 11, H, 12], sv_mask [N, 11], sv_hist_valid [N, 11, H]
    /// (H = protocol["history_len"]).
    ///
    /// Returns a float64 array [N, F, 5]: (mu_x_m, mu_y_m, sigma_x_m, sigma_y_m, rho) per
    /// future step, positions in each target's frame at t0 (road axes, the target at the
    /// origin). With a model of manoeuvre modes, the most probable mode (see predict_modes).
    fn predict<'py>(
        &self,
        py: Python<'py>,
        ov_hist: &Bound<'py, PyAny>,
        sv_hist: &Bound<'py, PyAny>,
        sv_mask: &Bound<'py, PyAny>,
        sv_hist_valid: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let inputs = self.inputs(ov_hist, sv_hist, sv_mask, sv_hist_valid)?;
        let future_len = inputs.protocol.future_len;
        let predictions = compute(py, || {
            let mut p = self.inner.lock().map_err(|_| poisoned())?;
            p.predict(&inputs.arrays()).map_err(|e| chain(&e))
        })?
        .map_err(Error::new_err)?;
        prediction_array(py, &predictions, future_len)
    }

    /// Every manoeuvre mode of every sample (same arguments as predict), as a dict of float64
    /// arrays: probability [N, M], mu_m [N, M, F, 2], sigma_m [N, M, F, 2], rho [N, M, F],
    /// dof [N, M, F] (inf where a step is Gaussian), and manoeuvres, the M mode names
    /// ("keep/normal", "left/normal", "right/normal", "keep/braking", ...). Positions in each
    /// target's frame at t0, like predict. A model without modes gives one mode ("all") of
    /// probability 1.
    fn predict_modes<'py>(
        &self,
        py: Python<'py>,
        ov_hist: &Bound<'py, PyAny>,
        sv_hist: &Bound<'py, PyAny>,
        sv_mask: &Bound<'py, PyAny>,
        sv_hist_valid: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let inputs = self.inputs(ov_hist, sv_hist, sv_mask, sv_hist_valid)?;
        let (n, f) = (inputs.n, inputs.protocol.future_len);
        let (modal, names) = compute(py, || {
            let mut p = self.inner.lock().map_err(|_| poisoned())?;
            let names = p.mode_names();
            p.predict_modes(&inputs.arrays())
                .map(|m| (m, names))
                .map_err(|e| chain(&e))
        })?
        .map_err(Error::new_err)?;
        let m = names.len();
        let mut probability = Vec::with_capacity(n * m);
        let (mut mu, mut sigma) = (
            Vec::with_capacity(n * m * f * 2),
            Vec::with_capacity(n * m * f * 2),
        );
        let (mut rho, mut dof) = (Vec::with_capacity(n * m * f), Vec::with_capacity(n * m * f));
        for target in &modal {
            probability.extend_from_slice(&target.probability);
            for p in &target.modes {
                for (k, g) in p.steps.iter().enumerate() {
                    mu.extend([g.mu_x_m, g.mu_y_m]);
                    sigma.extend([g.sigma_x_m, g.sigma_y_m]);
                    rho.push(g.rho);
                    dof.push(p.tail(k).dof());
                }
            }
        }
        let out = PyDict::new(py);
        out.set_item(
            "probability",
            probability.into_pyarray(py).reshape(vec![n, m])?,
        )?;
        out.set_item("mu_m", mu.into_pyarray(py).reshape(vec![n, m, f, 2])?)?;
        out.set_item("sigma_m", sigma.into_pyarray(py).reshape(vec![n, m, f, 2])?)?;
        out.set_item("rho", rho.into_pyarray(py).reshape(vec![n, m, f])?)?;
        out.set_item("dof", dof.into_pyarray(py).reshape(vec![n, m, f])?)?;
        out.set_item("manoeuvres", names)?;
        Ok(out)
    }

    /// Predicts every vehicle around `ego_id` at native frame `frame` of a recording in one
    /// batched call, as `trajrisk assess` does (its 11 lane-adjacency slots and every other
    /// vehicle of its carriageway within 100 m; those without a full history keep constant
    /// velocity).
    ///
    /// Returns a dict: "scene" (a scene-JSON dict for assess, with the predicted means in the
    /// road frame), "covariances" ({id: [F, 3] of sigma_x_m, sigma_y_m, rho, or [F, 4] with the
    /// Student t's dof last when the run's law is a t} for assess's uncertainty-aware mode),
    /// "predictions" ({id: [F, 5] in the road frame}), "frame", "ego_id".
    fn predict_scene<'py>(
        &self,
        py: Python<'py>,
        recording: &Recording,
        ego_id: i64,
        frame: i64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let ps = compute(py, || {
            let mut p = self.inner.lock().map_err(|_| (false, poisoned()))?;
            // The model's inputs are made with its run's history estimator, as `assess` does,
            // where the recording was read raw for a causal estimate and the run's is one.
            let run = trajrisk::runs::data_for_model(&recording.config, &p);
            let mut data = recording.config.clone();
            if recording.unit.causal && run.smoothing.mode == data.smoothing.mode {
                data.smoothing = run.smoothing;
            }
            let proto = recording
                .unit
                .protocol(&data)
                .map_err(|e| (crate::is_not_found(&e), chain(&e)))?;
            predict_scene(
                &recording.unit.recording,
                recording.index(),
                &proto,
                ego_id,
                frame,
                &mut p,
                SceneOptions::default(),
            )
            .map_err(|e| (false, chain(&e)))
        })?
        .map_err(|(_, m)| Error::new_err(m))?;
        let out = PyDict::new(py);
        let scene = pythonize::pythonize(py, &ps.scene)
            .map_err(|e| Error::new_err(format!("scene: {e}")))?;
        out.set_item("scene", scene)?;
        let covariances = PyDict::new(py);
        let predictions = PyDict::new(py);
        for (v, p) in ps.scene.others.iter().zip(&ps.predictions) {
            if let Some(p) = p {
                let full = prediction_array(py, std::slice::from_ref(p), p.steps.len())?;
                predictions
                    .set_item(v.id, full.reshape(vec![p.steps.len(), PREDICTION_COLUMNS])?)?;
                // A vehicle with modes carries each mode's law in the scene.
                if v.modes.is_some() {
                    continue;
                }
                let columns = if p.dof.is_empty() { 3 } else { 4 };
                let rows: Vec<f64> = p
                    .steps
                    .iter()
                    .enumerate()
                    .flat_map(|(k, g)| {
                        [g.sigma_x_m, g.sigma_y_m, g.rho, p.tail(k).dof()]
                            .into_iter()
                            .take(columns)
                    })
                    .collect();
                covariances.set_item(
                    v.id,
                    rows.into_pyarray(py)
                        .reshape(vec![p.steps.len(), columns])?,
                )?;
            }
        }
        out.set_item("covariances", covariances)?;
        out.set_item("predictions", predictions)?;
        out.set_item("frame", ps.frame)?;
        out.set_item("ego_id", ego_id)?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("<trajrisk.Predictor {}>", self.label)
    }
}

impl Predictor {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, trajrisk_model::predictor::Predictor>> {
        self.inner.lock().map_err(|_| Error::new_err(poisoned()))
    }
}

fn poisoned() -> String {
    "the predictor failed in an earlier call (a bug in trajrisk); load it again".to_owned()
}

fn shape(name: &str, expected: &str, got: &[usize]) -> PyErr {
    PyValueError::new_err(format!(
        "{name}: expected shape {expected}, got {}",
        shape_str(got)
    ))
}

/// Arrays in the cache layout, checked against the model's protocol.
struct Inputs {
    n: usize,
    protocol: trajrisk_core::TimeProtocol,
    ov: Vec<f32>,
    sv: Vec<f32>,
    mask: Vec<f32>,
    valid: Vec<f32>,
}

impl Inputs {
    fn arrays(&self) -> SampleArrays<'_> {
        SampleArrays {
            n: self.n,
            protocol: self.protocol,
            ov_hist: &self.ov,
            sv_hist: &self.sv,
            sv_mask: &self.mask,
            sv_hist_valid: &self.valid,
            fut: None,
            manoeuvre: None,
        }
    }
}

impl Predictor {
    /// The four input arrays of predict and predict_modes, shapes and 0/1 masks checked.
    fn inputs(
        &self,
        ov_hist: &Bound<'_, PyAny>,
        sv_hist: &Bound<'_, PyAny>,
        sv_mask: &Bound<'_, PyAny>,
        sv_hist_valid: &Bound<'_, PyAny>,
    ) -> PyResult<Inputs> {
        let protocol = self.lock()?.config.model.protocol();
        let h = protocol.history_len;
        let ov = f32_array(ov_hist, "ov_hist")?;
        let n = match ov.shape[..] {
            [n, t, OV_RAW_FEATURES] if t == h => n,
            _ => {
                return Err(shape(
                    "ov_hist",
                    &format!("[N, {h}, {OV_RAW_FEATURES}]"),
                    &ov.shape,
                ));
            }
        };
        let sv = f32_array(sv_hist, "sv_hist")?;
        if sv.shape != [n, SV_SLOTS, h, SV_RAW_FEATURES] {
            return Err(shape(
                "sv_hist",
                &format!("[{n}, {SV_SLOTS}, {h}, {SV_RAW_FEATURES}]"),
                &sv.shape,
            ));
        }
        let mask = f32_array(sv_mask, "sv_mask")?;
        if mask.shape != [n, SV_SLOTS] {
            return Err(shape("sv_mask", &format!("[{n}, {SV_SLOTS}]"), &mask.shape));
        }
        let valid = f32_array(sv_hist_valid, "sv_hist_valid")?;
        if valid.shape != [n, SV_SLOTS, h] {
            return Err(shape(
                "sv_hist_valid",
                &format!("[{n}, {SV_SLOTS}, {h}]"),
                &valid.shape,
            ));
        }
        for (name, a) in [("sv_mask", &mask.data), ("sv_hist_valid", &valid.data)] {
            if let Some(v) = a.iter().find(|&&v| v != 0.0 && v != 1.0) {
                return Err(PyValueError::new_err(format!(
                    "{name}: {v} (must be 0 or 1)"
                )));
            }
        }
        Ok(Inputs {
            n,
            protocol,
            ov: ov.data,
            sv: sv.data,
            mask: mask.data,
            valid: valid.data,
        })
    }
}
