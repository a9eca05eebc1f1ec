//! `trajrisk.assess`: the risk engine on a scene in the scene-JSON schema (the same scene the
//! `trajrisk risk` command reads), in the paper's mean mode or the uncertainty-aware mode.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use trajrisk::risk::{UncertainAssessment, UncertainCandidate, assess_uncertain};
use trajrisk::view::CandidateJson;
use trajrisk_core::scene::Scene;
use trajrisk_core::{Gaussian2, Prediction};
use trajrisk_risk::{
    Assessment as RustAssessment, CandidateRisk, RiskConfig, assess as rust_assess,
};

use crate::arrays::{f64_array, shape_str};
use crate::{Error, chain, compute, io_or_error, lib_error, located};

/// A float64 numpy array of any shape.
type F64Array<'py> = Bound<'py, PyArrayDyn<f64>>;

/// `obj` with every numpy array inside (at any depth of dicts and lists) replaced by its
/// `tolist()`, so that scenes may hold arrays where the schema has lists; `None` when there is
/// none.
fn lists_for_arrays<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Option<Bound<'py, PyAny>>> {
    let py = obj.py();
    if let Ok(d) = obj.cast::<PyDict>() {
        let out = PyDict::new(py);
        let mut changed = false;
        for (k, v) in d.iter() {
            match lists_for_arrays(&v)? {
                Some(new) => {
                    changed = true;
                    out.set_item(k, new)?;
                }
                None => out.set_item(k, v)?,
            }
        }
        return Ok(changed.then(|| out.into_any()));
    }
    if let Ok(l) = obj.cast::<PyList>() {
        let mut changed = false;
        let mut items = Vec::with_capacity(l.len());
        for v in l.iter() {
            match lists_for_arrays(&v)? {
                Some(new) => {
                    changed = true;
                    items.push(new);
                }
                None => items.push(v),
            }
        }
        return Ok(if changed {
            Some(PyList::new(py, items)?.into_any())
        } else {
            None
        });
    }
    if obj.hasattr("__array__")? && obj.hasattr("tolist")? {
        return obj.call_method0("tolist").map(Some);
    }
    Ok(None)
}

/// The scene argument: a dict in the scene-JSON schema, a JSON string, or a path to a scene
/// file. Errors name the field (and, for JSON text, the line and column), as the CLI's.
pub fn scene_from(obj: &Bound<'_, PyAny>) -> PyResult<Scene> {
    let (scene, origin) = if obj.is_instance_of::<PyDict>() {
        let from_dict = |obj: &Bound<'_, PyAny>| -> Result<Scene, String> {
            let mut de = pythonize::Depythonizer::from_object(obj);
            serde_path_to_error::deserialize(&mut de).map_err(|e| located("scene", e))
        };
        // Lists as the schema has them are read directly; only a scene that fails to read is
        // searched for numpy arrays (read again with their tolist()), so that the common
        // case pays for no copy.
        let scene = match from_dict(obj) {
            Ok(scene) => Ok(scene),
            Err(first) => match lists_for_arrays(obj)? {
                Some(converted) => from_dict(&converted),
                None => Err(first),
            },
        };
        (scene, "scene".to_owned())
    } else if let Ok(text) = obj.cast::<PyString>() {
        let text: String = text.extract()?;
        (parse_json(&text, "scene"), "scene".to_owned())
    } else if let Ok(path) = obj.extract::<PathBuf>() {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| io_or_error(&e, format!("reading scene {}: {e}", path.display())))?;
        let name = path.display().to_string();
        (parse_json(&text, &name), name)
    } else {
        return Err(PyTypeError::new_err(format!(
            "scene: expected a dict in the scene-JSON schema, a JSON string or a path, got {}",
            obj.get_type().name()?
        )));
    };
    let scene = scene.map_err(PyValueError::new_err)?;
    scene
        .validate()
        .map_err(|e| PyValueError::new_err(format!("{origin}: invalid scene: {e}")))?;
    Ok(scene)
}

fn parse_json(text: &str, origin: &str) -> Result<Scene, String> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| located(origin, e))
}

/// The config argument: None (Table IV), a dict of the `[risk]` table, or a path to a TOML run
/// configuration whose `[risk]` table is read (as `--config` of the CLI).
pub fn risk_config_from(obj: Option<&Bound<'_, PyAny>>) -> PyResult<RiskConfig> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(RiskConfig::default());
    };
    let config: RiskConfig = if obj.is_instance_of::<PyDict>() {
        let mut de = pythonize::Depythonizer::from_object(obj);
        serde_path_to_error::deserialize(&mut de)
            .map_err(|e| PyValueError::new_err(located("config", e)))?
    } else if let Ok(path) = obj.extract::<PathBuf>() {
        trajrisk::config::RunFile::load(Some(&path))
            .map(|f| f.risk().clone())
            .map_err(|e| lib_error(e.as_ref()))?
    } else {
        return Err(PyTypeError::new_err(format!(
            "config: expected None, a dict of the [risk] table or a path to a TOML file, got {}",
            obj.get_type().name()?
        )));
    };
    config
        .validate()
        .map_err(|e| PyValueError::new_err(format!("config: invalid risk configuration: {e}")))?;
    Ok(config)
}

/// Per other vehicle of `scene` (in scene order), its prediction from the scene's predicted
/// means and the `covariances` rows `(sigma_x_m, sigma_y_m, rho)` given for its id, with a
/// fourth column `dof` when the step's law is a Student t (finite, at least 1).
fn predictions_from(
    scene: &Scene,
    covariances: &Bound<'_, PyDict>,
) -> PyResult<Vec<Option<Prediction>>> {
    let mut out: Vec<Option<Prediction>> = vec![None; scene.others.len()];
    for (key, value) in covariances.iter() {
        let id: u64 = key.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "covariances: keys must be vehicle ids (int), got {}",
                key.repr().map_or_else(|_| "?".into(), |r| r.to_string())
            ))
        })?;
        let name = format!("covariances[{id}]");
        let Some(k) = scene.others.iter().position(|v| v.id == id) else {
            return Err(PyValueError::new_err(format!(
                "{name}: the scene has no other vehicle with id {id}"
            )));
        };
        let v = &scene.others[k];
        let Some(means) = &v.predicted else {
            return Err(PyValueError::new_err(format!(
                "{name}: vehicle {id} has no `predicted` positions to draw around"
            )));
        };
        let rows = f64_array(&value, &name)?;
        let columns = match rows.shape[..] {
            [s, c @ (3 | 4)] if s == means.len() => c,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "{name}: expected shape ({}, 3) (sigma_x_m, sigma_y_m, rho per predicted point) or ({}, 4) (and a Student t's dof), got {}",
                    means.len(),
                    means.len(),
                    shape_str(&rows.shape)
                )));
            }
        };
        let mut dof = Vec::new();
        if columns == 4 {
            for (j, r) in rows.data.chunks_exact(4).enumerate() {
                // f64_array has refused non-finite values already.
                let tail = trajrisk_core::Tail::from_dof(Some(r[3]));
                if !tail.is_valid() {
                    return Err(PyValueError::new_err(format!(
                        "{name}: row {j}: dof = {} (must be >= {}; three columns for a Gaussian)",
                        r[3],
                        trajrisk_core::law::MIN_DOF
                    )));
                }
                dof.push(r[3]);
            }
        }
        let steps = means
            .iter()
            .zip(rows.data.chunks_exact(columns))
            .enumerate()
            .map(|(j, (m, r))| {
                let g = Gaussian2 {
                    mu_x_m: m[0],
                    mu_y_m: m[1],
                    sigma_x_m: r[0],
                    sigma_y_m: r[1],
                    rho: r[2],
                };
                if r[0] > 0.0 && r[1] > 0.0 && r[2] > -1.0 && r[2] < 1.0 {
                    Ok(g)
                } else {
                    Err(PyValueError::new_err(format!(
                        "{name}: row {j}: sigma_x_m = {}, sigma_y_m = {}, rho = {} (sigmas must be positive, rho in (-1, 1))",
                        r[0], r[1], r[2]
                    )))
                }
            })
            .collect::<PyResult<Vec<_>>>()?;
        out[k] = Some(Prediction {
            step_s: scene.step_s,
            steps,
            dof,
        });
    }
    Ok(out)
}

/// Assesses every ego candidate of a scene (paper section V): risk maps, per-candidate
/// summaries, the optional behaviours and the recommended behaviour.
///
/// scene: a dict in the scene-JSON schema of `trajrisk risk` (numpy arrays allowed where it
///     has lists), a JSON string, or a path to a scene file.
/// config: None (Table IV), a dict of the [risk] table, or a path to a TOML run
///     configuration (its [risk] table).
/// covariances: for the uncertainty-aware mode, {vehicle id: [S, 3] array of (sigma_x_m,
///     sigma_y_m, rho)} per predicted point of that vehicle, or [S, 4] with a Student t's
///     degrees of freedom last (finite, >= 1); each listed vehicle is drawn `samples` times
///     around its predicted means (one radius quantile and direction per trajectory: for a
///     Gaussian one standard-normal pair), the others keep their predicted or
///     constant-velocity motion. A scene's `modes` with a `covariance` are drawn too,
///     `samples` per vehicle spread over its modes by probability.
/// samples, seed: number of draws per vehicle and the seed of the draws.
///
/// Returns an Assessment.
#[pyfunction]
#[pyo3(signature = (scene, config = None, *, covariances = None, samples = 100, seed = 0))]
pub fn assess(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    config: Option<&Bound<'_, PyAny>>,
    covariances: Option<&Bound<'_, PyAny>>,
    samples: usize,
    seed: u64,
) -> PyResult<Assessment> {
    let scene = scene_from(scene)?;
    let config = risk_config_from(config)?;
    let predictions = match covariances.filter(|c| !c.is_none()) {
        None => None,
        Some(c) => {
            let c = c.cast::<PyDict>().map_err(|_| {
                PyTypeError::new_err("covariances: expected a dict {vehicle id: [S, 3] array}")
            })?;
            if samples == 0 {
                return Err(PyValueError::new_err(
                    "samples = 0 with covariances (the uncertainty-aware mode needs at least 1)",
                ));
            }
            Some(predictions_from(&scene, c)?)
        }
    };
    let (mean, uncertain) = compute(py, move || {
        let mut mean = rust_assess(&scene, &config).map_err(|e| chain(&e))?;
        // Draws of the covariances given here, or of the scene's own modes' laws.
        let drawn_modes = scene.others.iter().any(|v| {
            v.modes
                .as_ref()
                .is_some_and(|m| m.iter().any(|m| m.covariance.is_some()))
        });
        let draws = predictions.is_some() || drawn_modes;
        let uncertain = if draws && samples > 0 {
            let laws = predictions.unwrap_or_default();
            Some(
                assess_uncertain(&scene, &laws, &mut mean, &config, samples, seed)
                    .map_err(|e| chain(&e))?,
            )
        } else {
            None
        };
        Ok::<_, String>((mean, uncertain))
    })?
    .map_err(Error::new_err)?;
    Ok(Assessment { mean, uncertain })
}

/// The result of `trajrisk.assess`. Maps are numpy arrays indexed [lateral, a_x, t]; lists and
/// dicts are built on each access (keep a reference rather than asking again in a loop).
#[pyclass(frozen, module = "trajrisk")]
#[derive(Debug)]
pub struct Assessment {
    mean: RustAssessment,
    uncertain: Option<UncertainAssessment>,
}

/// A candidate as the command line's JSON views it ([`CandidateJson`]), as a dict.
fn candidate_dict<'py>(
    py: Python<'py>,
    c: &CandidateRisk,
    u: Option<&UncertainCandidate>,
) -> PyResult<Bound<'py, PyDict>> {
    let view = CandidateJson::new(c, u);
    pythonize::pythonize(py, &view)
        .map_err(|e| Error::new_err(format!("candidate: {e}")))?
        .cast_into::<PyDict>()
        .map_err(|e| Error::new_err(format!("candidate: {e}")))
}

fn maps_array<'py, 'a>(
    py: Python<'py>,
    maps: impl Iterator<Item = &'a [f64]>,
    n_maps: usize,
    n_accel: usize,
    n_times: usize,
) -> PyResult<F64Array<'py>> {
    let flat: Vec<f64> = maps.flat_map(|m| m.iter().copied()).collect();
    flat.into_pyarray(py)
        .reshape(vec![n_maps, n_accel, n_times])
}

#[pymethods]
impl Assessment {
    /// Times of the risk grid, s since t0: [n_t].
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> F64Array<'py> {
        self.mean.time_s.clone().into_pyarray(py).to_dyn().clone()
    }

    /// Longitudinal accelerations of the candidates, m/s²: [n_a].
    #[getter]
    fn accel_mps2<'py>(&self, py: Python<'py>) -> F64Array<'py> {
        self.mean
            .accel_mps2
            .clone()
            .into_pyarray(py)
            .to_dyn()
            .clone()
    }

    /// Lateral behaviour of each map ("keep", "left", "right"), in map order.
    #[getter]
    fn laterals(&self) -> Vec<&'static str> {
        self.mean.maps.iter().map(|m| m.lateral.as_str()).collect()
    }

    /// Lane centre each map's candidates end in, m.
    #[getter]
    fn target_y_m(&self) -> Vec<f64> {
        self.mean.maps.iter().map(|m| m.target_y_m).collect()
    }

    /// Risk(t) of eq. 21: [lateral, a_x, t].
    #[getter]
    fn maps<'py>(&self, py: Python<'py>) -> PyResult<F64Array<'py>> {
        let m = &self.mean;
        maps_array(
            py,
            m.maps.iter().map(|m| m.risk.as_slice()),
            m.maps.len(),
            m.accel_mps2.len(),
            m.time_s.len(),
        )
    }

    /// max_t Risk(t) per candidate: [lateral, a_x].
    #[getter]
    fn max_risk<'py>(&self, py: Python<'py>) -> PyResult<F64Array<'py>> {
        let m = &self.mean;
        let v: Vec<f64> = m.candidates.iter().map(|c| c.max_risk).collect();
        v.into_pyarray(py)
            .reshape(vec![m.maps.len(), m.accel_mps2.len()])
    }

    /// One dict per candidate, map-major (all a_x of map 0, then map 1, ...): lateral,
    /// target_y_m, accel_mps2, longitudinal, max_risk, risk_rise, first_contact_s,
    /// first_contact_id, admissible, mean_risk, collision_probability (over the modes and, in
    /// the uncertainty-aware mode, the draws; 0 or 1 without either), collision_probability_ahead
    /// (the vehicles ahead of the ego at t0 only), vehicles (id, ttc_s, collides,
    /// min_distance_m), and in the uncertainty-aware mode max_expected_risk (the peak of
    /// E[Risk(t)]) and expected_max_risk (E[max_t Risk(t)]).
    #[getter]
    fn candidates<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let u = self.uncertain.as_ref().map(|u| &u.candidates);
        self.mean
            .candidates
            .iter()
            .enumerate()
            .map(|(i, c)| candidate_dict(py, c, u.and_then(|u| u.get(i))))
            .collect()
    }

    /// The recommended candidate (a candidate dict) with `admissible` and `reason`.
    #[getter]
    fn recommended<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.mean.recommendation;
        let u = self
            .uncertain
            .as_ref()
            .and_then(|u| u.candidates.get(r.index));
        let d = candidate_dict(py, self.mean.recommended(), u)?;
        d.set_item("index", r.index)?;
        d.set_item("admissible", r.admissible)?;
        d.set_item("reason", &r.reason)?;
        Ok(d)
    }

    /// The optional behaviours: per lateral behaviour, the admissible a_x interval
    /// (dicts of lateral, accel_min_mps2, accel_max_mps2).
    #[getter]
    fn optional<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.mean
            .optional
            .iter()
            .map(|o| {
                let d = PyDict::new(py);
                d.set_item("lateral", o.lateral.as_str())?;
                d.set_item("accel_min_mps2", o.accel_min_mps2)?;
                d.set_item("accel_max_mps2", o.accel_max_mps2)?;
                Ok(d)
            })
            .collect()
    }

    /// The lowest peak risk of a contact-free candidate, or None.
    #[getter]
    fn criterion_reference(&self) -> Option<f64> {
        self.mean.criterion_reference
    }

    /// Ids of the vehicles in the union of eq. 21.
    #[getter]
    fn in_union(&self) -> Vec<u64> {
        self.mean.in_union.clone()
    }

    /// Ids of the vehicles out of every candidate's reach (left out of the union).
    #[getter]
    fn out_of_reach(&self) -> Vec<u64> {
        self.mean.out_of_reach.clone()
    }

    /// Draws per vehicle in the uncertainty-aware mode (0 in the mean mode).
    #[getter]
    fn samples(&self) -> usize {
        self.uncertain.as_ref().map_or(0, |u| u.samples)
    }

    /// E[Risk(t)] over the draws, [lateral, a_x, t]; None in the mean mode.
    #[getter]
    fn expected_maps<'py>(&self, py: Python<'py>) -> PyResult<Option<F64Array<'py>>> {
        let Some(u) = &self.uncertain else {
            return Ok(None);
        };
        let m = &self.mean;
        maps_array(
            py,
            u.expected_maps.iter().map(Vec::as_slice),
            u.expected_maps.len(),
            m.accel_mps2.len(),
            m.time_s.len(),
        )
        .map(Some)
    }

    fn __repr__(&self) -> String {
        let r = self.mean.recommended();
        format!(
            "<trajrisk.Assessment: {} candidates ({} lateral x {} a_x), {} times; recommended {} at a_x = {} m/s², max risk {:.4}{}>",
            self.mean.candidates.len(),
            self.mean.maps.len(),
            self.mean.accel_mps2.len(),
            self.mean.time_s.len(),
            r.lateral.as_str(),
            r.accel_mps2,
            r.max_risk,
            match &self.uncertain {
                Some(u) => format!(", {} draws per vehicle", u.samples),
                None => String::new(),
            }
        )
    }
}
