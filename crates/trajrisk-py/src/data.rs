//! `trajrisk.read_recording`, `trajrisk.prepare`, `trajrisk.load_cache`: the readers and the
//! sample cache of `trajrisk-data`, as the `trajrisk prepare` / `assess` commands use them.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use numpy::IntoPyArray;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use trajrisk_data::DataConfig;
use trajrisk_data::cache::{SAMPLES_FILE, SampleCache};
use trajrisk_data::read::{
    Format, NoProgress, ReadUnit, RecordingChoice, choose_recording, read_recordings,
};
use trajrisk_data::samples::FrameIndex;

use crate::{WithContext, chain, compute, is_not_found, lib_error, located};

/// The format argument.
pub(crate) fn format_from(name: &str) -> PyResult<Format> {
    match name {
        "highd" => Ok(Format::Highd),
        "ngsim" => Ok(Format::Ngsim),
        "commonroad" => Ok(Format::Commonroad),
        _ => Err(PyValueError::new_err(format!(
            "format = {name:?} (expected \"highd\", \"ngsim\" or \"commonroad\")"
        ))),
    }
}

/// One path or a list of paths.
pub(crate) fn paths_from(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<PathBuf>> {
    if let Ok(p) = obj.extract::<PathBuf>() {
        return Ok(vec![p]);
    }
    if let Ok(list) = obj.extract::<Vec<PathBuf>>() {
        if list.is_empty() {
            return Err(PyValueError::new_err(format!("{name}: no paths given")));
        }
        return Ok(list);
    }
    Err(PyTypeError::new_err(format!(
        "{name}: expected a path or a list of paths, got {}",
        obj.get_type().name()?
    )))
}

/// The config argument: None (the paper's protocol), a dict of the `[data]` table, or a path
/// to a TOML run configuration (its `[data]` table, as `--config` of the CLI).
pub fn data_config_from(obj: Option<&Bound<'_, PyAny>>) -> PyResult<DataConfig> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(DataConfig::default());
    };
    if obj.is_instance_of::<PyDict>() {
        let mut de = pythonize::Depythonizer::from_object(obj);
        return serde_path_to_error::deserialize(&mut de)
            .map_err(|e| PyValueError::new_err(located("config", e)));
    }
    if let Ok(path) = obj.extract::<PathBuf>() {
        return trajrisk::config::RunFile::load(Some(&path))
            .map(|f| f.data().clone())
            .map_err(|e| lib_error(e.as_ref()));
    }
    Err(PyTypeError::new_err(format!(
        "config: expected None, a dict of the [data] table or a path to a TOML file, got {}",
        obj.get_type().name()?
    )))
}

/// A recording as the readers give it: tracks in the road frame (x along the driving
/// direction, y to the left, m; box centres), lane centres per carriageway.
#[pyclass(frozen, module = "trajrisk")]
#[derive(Debug)]
pub struct Recording {
    pub(crate) unit: ReadUnit,
    pub(crate) config: DataConfig,
    index: OnceLock<FrameIndex>,
}

impl Recording {
    /// The frame index of the recording (built on first use).
    pub(crate) fn index(&self) -> &FrameIndex {
        self.index
            .get_or_init(|| FrameIndex::new(&self.unit.recording))
    }
}

#[pymethods]
impl Recording {
    /// Recording id (highD's; numbered from 1 in input order for NGSIM and CommonRoad).
    #[getter]
    fn recording_id(&self) -> i64 {
        self.unit.recording.recording_id
    }

    /// Native sampling rate, Hz.
    #[getter]
    fn frame_rate_hz(&self) -> f64 {
        self.unit.recording.frame_rate_hz
    }

    /// The files the recording was read from.
    #[getter]
    fn files(&self) -> Vec<String> {
        self.unit
            .files
            .iter()
            .map(|p| p.display().to_string())
            .collect()
    }

    /// Per carriageway, the lane centres in the road frame (index 0 = leftmost lane), m.
    #[getter]
    fn lane_centres_y_m(&self) -> Vec<Vec<f64>> {
        self.unit
            .recording
            .carriageways
            .iter()
            .map(|c| c.lane_centres_y_m.clone())
            .collect()
    }

    /// Per carriageway, the lane markings from left to right, m (empty where the dataset has
    /// none).
    #[getter]
    fn markings_y_m(&self) -> Vec<Vec<f64>> {
        self.unit
            .recording
            .carriageways
            .iter()
            .map(|c| c.markings_y_m.clone())
            .collect()
    }

    /// One dict per track (a vehicle with gaps appears once per contiguous piece): track_id,
    /// carriageway, length_m, width_m, and numpy arrays over its frames: frame, t_s
    /// (frame / frame_rate_hz), x_m, y_m, vx_mps, vy_mps, ax_mps2, ay_mps2, lane (0 =
    /// leftmost). Built on each access.
    #[getter]
    fn tracks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let rec = &self.unit.recording;
        let list = PyList::empty(py);
        for t in &rec.tracks {
            let d = PyDict::new(py);
            d.set_item("track_id", t.track_id)?;
            d.set_item("carriageway", t.carriageway)?;
            d.set_item("length_m", t.size.length_m)?;
            d.set_item("width_m", t.size.width_m)?;
            let frames: Vec<i64> = (0..t.states.len() as i64)
                .map(|k| t.first_frame + k)
                .collect();
            let t_s: Vec<f64> = frames
                .iter()
                .map(|&f| f as f64 / rec.frame_rate_hz)
                .collect();
            d.set_item("frame", frames.into_pyarray(py))?;
            d.set_item("t_s", t_s.into_pyarray(py))?;
            let column = |f: fn(&trajrisk_core::VehicleState) -> f64| -> Vec<f64> {
                t.states.iter().map(f).collect()
            };
            d.set_item("x_m", column(|s| s.x_m).into_pyarray(py))?;
            d.set_item("y_m", column(|s| s.y_m).into_pyarray(py))?;
            d.set_item("vx_mps", column(|s| s.vx_mps).into_pyarray(py))?;
            d.set_item("vy_mps", column(|s| s.vy_mps).into_pyarray(py))?;
            d.set_item("ax_mps2", column(|s| s.ax_mps2).into_pyarray(py))?;
            d.set_item("ay_mps2", column(|s| s.ay_mps2).into_pyarray(py))?;
            d.set_item("lane", t.lane.clone().into_pyarray(py))?;
            list.append(d)?;
        }
        Ok(list)
    }

    fn __len__(&self) -> usize {
        self.unit.recording.tracks.len()
    }

    fn __repr__(&self) -> String {
        let r = &self.unit.recording;
        format!(
            "<trajrisk.Recording {}: {} tracks, {} carriageways, {} Hz>",
            r.recording_id,
            r.tracks.len(),
            r.carriageways.len(),
            r.frame_rate_hz
        )
    }
}

/// Reads one recording in the road frame, as the `trajrisk assess` command does.
///
/// path: a recording's file or a directory (or a list of them), as `--input`.
/// format: "highd", "ngsim" or "commonroad".
/// config: None, a dict of the [data] table or a path to a TOML run configuration.
/// recording: the recording id to return when the input holds several.
#[pyfunction]
#[pyo3(signature = (path, format = "highd", *, config = None, recording = None))]
pub fn read_recording(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    format: &str,
    config: Option<&Bound<'_, PyAny>>,
    recording: Option<i64>,
) -> PyResult<Recording> {
    let inputs = paths_from(path, "path")?;
    let format = format_from(format)?;
    let config = data_config_from(config)?;
    let read_config = config.clone();
    let mut units = compute(py, move || {
        read_recordings(format, &inputs, &read_config, &NoProgress, false).map(|(units, _)| units)
    })?
    .map_err(|e| lib_error(&WithContext::new("reading the recording", e)))?;
    let index = match choose_recording(&units, recording) {
        Ok(i) => i,
        Err(e @ RecordingChoice::Ambiguous(_)) => {
            return Err(crate::Error::new_err(format!(
                "{e}; choose one with recording="
            )));
        }
        Err(e) => return Err(crate::Error::new_err(e.to_string())),
    };
    Ok(Recording {
        unit: units.swap_remove(index),
        config,
        index: OnceLock::new(),
    })
}

/// Prepares a sample cache as `trajrisk prepare` does (same progress bar on stderr, same
/// errors).
///
/// inputs: a recording's file or a directory, or a list of them.
/// out: the cache directory to write (replaced if it is a cache).
/// config: None, a dict of the [data] table or a path to a TOML run configuration.
/// format: "highd", "ngsim" or "commonroad"; progress: draw the progress bar.
///
/// Returns the summary (the command's --json object without elapsed_s) as a dict.
#[pyfunction]
#[pyo3(signature = (inputs, out, config = None, *, format = "highd", progress = true))]
pub fn prepare<'py>(
    py: Python<'py>,
    inputs: &Bound<'py, PyAny>,
    out: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    format: &str,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let inputs = paths_from(inputs, "inputs")?;
    let format = format_from(format)?;
    let config = data_config_from(config)?;
    let out_dir = out.clone();
    let summary = compute(py, move || {
        let bar = trajrisk::progress::Bar::new(!progress);
        let result = trajrisk_data::prepare::prepare(format, &inputs, &out_dir, &config, &bar);
        bar.finish();
        result
    })?
    .map_err(|e| lib_error(&WithContext::new(format!("preparing {}", out.display()), e)))?;
    pythonize::pythonize(py, &summary).map_err(|e| crate::Error::new_err(format!("summary: {e}")))
}

/// One tensor of a safetensors file: name, dtype, shape, offset of its first byte in the
/// data section.
type TensorLayout = (String, String, Vec<usize>, u64);

/// Reads the JSON header of a safetensors file: per tensor (dtype, shape, begin, end), and
/// where the data starts.
fn safetensors_layout(path: &Path) -> Result<(u64, Vec<TensorLayout>), String> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut len = [0u8; 8];
    f.read_exact(&mut len)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let n = u64::from_le_bytes(len);
    let mut header = vec![0u8; usize::try_from(n).map_err(|e| e.to_string())?];
    f.read_exact(&mut header)
        .map_err(|e| format!("{}: header: {e}", path.display()))?;
    let header: serde_json::Value =
        serde_json::from_slice(&header).map_err(|e| format!("{}: header: {e}", path.display()))?;
    let mut out = Vec::new();
    for (name, t) in header.as_object().into_iter().flatten() {
        if name == "__metadata__" {
            continue;
        }
        let dtype = t["dtype"].as_str().unwrap_or_default().to_owned();
        let shape = t["shape"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_u64())
                    .map(|v| v as usize)
                    .collect()
            })
            .unwrap_or_default();
        let begin = t["data_offsets"][0].as_u64().unwrap_or_default();
        out.push((name.clone(), dtype, shape, begin));
    }
    Ok((8 + n, out))
}

/// Opens a sample cache (checked as every command checks it) and returns its arrays,
/// memory-mapped read-only (`numpy.memmap`), and its manifest.
///
/// Returns a dict: one array per tensor of samples.safetensors (ov_hist [N, 16, 6], sv_hist
/// [N, 11, 16, 12], sv_mask, sv_hist_valid, sv_id, fut, recording, vehicle_id, t0_frame,
/// split) and "manifest" (the manifest as a dict).
#[pyfunction]
pub fn load_cache<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let d = dir.clone();
    let (manifest, layout) = compute(py, move || {
        let cache = SampleCache::open(&d).map_err(|e| {
            let e = WithContext::new(format!("opening sample cache {}", d.display()), e);
            (is_not_found(&e), chain(&e))
        })?;
        let layout = safetensors_layout(&d.join(SAMPLES_FILE)).map_err(|m| (false, m))?;
        Ok::<_, (bool, String)>((cache.manifest().clone(), layout))
    })?
    .map_err(|(not_found, m)| {
        if not_found {
            pyo3::exceptions::PyFileNotFoundError::new_err(m)
        } else {
            crate::Error::new_err(m)
        }
    })?;
    let np = py.import("numpy")?;
    let out = PyDict::new(py);
    let path = dir.join(SAMPLES_FILE);
    let (data_start, tensors) = layout;
    for (name, dtype, shape, begin) in tensors {
        let np_dtype = match dtype.as_str() {
            "F32" => "<f4",
            "F64" => "<f8",
            "I32" => "<i4",
            "I64" => "<i8",
            "U8" => "u1",
            other => {
                return Err(crate::Error::new_err(format!(
                    "{}: tensor {name} has dtype {other}, which load_cache does not know",
                    path.display()
                )));
            }
        };
        let array = if shape.contains(&0) {
            np.call_method1("zeros", (shape.clone(), np_dtype))?
        } else {
            let kwargs = PyDict::new(py);
            kwargs.set_item("dtype", np_dtype)?;
            kwargs.set_item("mode", "r")?;
            kwargs.set_item("offset", data_start + begin)?;
            kwargs.set_item("shape", shape.clone())?;
            np.getattr("memmap")?.call((path.clone(),), Some(&kwargs))?
        };
        out.set_item(name, array)?;
    }
    let manifest = pythonize::pythonize(py, &manifest)
        .map_err(|e| crate::Error::new_err(format!("manifest: {e}")))?;
    out.set_item("manifest", manifest)?;
    Ok(out)
}
