//! `trajrisk.replay`: the decisions checked against recorded traffic, as `trajrisk replay`
//! does (same library call, same summary and rows).

use std::path::PathBuf;

use pyo3::prelude::*;
use trajrisk::config::RunFile;
use trajrisk::replay::{ReplayOptions, replay as run_replay};
use trajrisk::runs::{ModelSource, data_for_model};
use trajrisk_data::prepare::{Format, NoProgress, read_recordings};

use crate::data::{format_from, paths_from};
use crate::{WithContext, compute, lib_error};

/// Replays recordings as `trajrisk replay` does: every ego every `every_s` seconds with a full
/// history and future is assessed with the model's predictions (`samples` draws per vehicle,
/// seeded), and its recommended candidate is checked against the other vehicles' recorded
/// futures, beside the same engine fed constant-velocity predictions.
///
/// inputs: a recording's file or a directory, or a list of them.
/// format: "highd", "ngsim" or "commonroad".
/// run: a run directory of `trajrisk train` (None: the shipped model for the input's traffic).
/// config: None or a path to a TOML run configuration (its [data] and [risk] tables).
/// candidates: list every candidate in each scene's row (`scenes[i]["candidates"]`).
///
/// Returns {"summary": ..., "scenes": [...]}: the command's --json object.
#[pyfunction]
#[pyo3(signature = (inputs, format = "commonroad", *, run = None, config = None, every_s = 3.0, samples = 100, seed = 7, candidates = false, progress = true))]
#[allow(clippy::too_many_arguments)]
pub fn replay<'py>(
    py: Python<'py>,
    inputs: &Bound<'py, PyAny>,
    format: &str,
    run: Option<PathBuf>,
    config: Option<PathBuf>,
    every_s: f64,
    samples: usize,
    seed: u64,
    candidates: bool,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let inputs = paths_from(inputs, "inputs")?;
    let format = format_from(format)?;
    let file = RunFile::load(config.as_deref()).map_err(|e| lib_error(e.as_ref()))?;
    let real = matches!(format, Format::Commonroad | Format::Ngsim);
    let result = compute(py, move || -> anyhow::Result<_> {
        let model = ModelSource::for_input(run.as_deref(), real);
        let mut predictor = model.predictor(64)?;
        let data = data_for_model(file.data(), &predictor);
        let (units, _) = read_recordings(format, &inputs, &data, &NoProgress, false)
            .map_err(|e| WithContext::new("reading the recordings", e))?;
        let options = ReplayOptions {
            every_s,
            samples,
            seed,
            candidates,
            ..ReplayOptions::default()
        };
        let bar = trajrisk::progress::Bar::new(!progress);
        let result = run_replay(&units, &data, &mut predictor, file.risk(), &options, &bar);
        bar.finish();
        Ok(result?)
    })?
    .map_err(|e| lib_error(e.as_ref()))?;
    pythonize::pythonize(py, &result).map_err(|e| crate::Error::new_err(format!("replay: {e}")))
}
