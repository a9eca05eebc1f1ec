//! `trajrisk.screen_to_parquet`, `trajrisk.screen_recordings`, `trajrisk.screen_columns`: the
//! screening of `trajrisk screen` (the same library call), the recordings an input list holds
//! (the partitions of `trajrisk.dask.screen`) and the table's columns. `trajrisk.screen`,
//! which returns a `pyarrow.Table`, and `trajrisk.dask` are the package's Python part.

use std::path::PathBuf;

use pyo3::prelude::*;
use trajrisk::config::RunFile;
use trajrisk::screen::table::COLUMNS;
use trajrisk::screen::{ScreenJob, ScreenOptions, run_job};
use trajrisk_data::read::Format;

use crate::data::{format_from, paths_from};
use crate::{WithContext, compute, lib_error};

/// Screens recordings into a Parquet file as `trajrisk screen --out` does (same columns,
/// metadata, errors; written atomically).
///
/// inputs: a recording's file or a directory, or a list of them.
/// out: the Parquet file to write (replaced atomically).
/// format: "highd", "ngsim" or "commonroad"; every_s: seconds between screened instants on
///     the recording's frame grid (0: every frame); predict: the predictive columns (False:
///     --no-predict); run: a trained run directory (default: the shipped model for the
///     input's kind of traffic); config: a TOML run configuration ([data], [risk]);
///     first_recording_id: NGSIM and CommonRoad only, the id of the first recording read
///     (default 1); progress: draw the progress bar on stderr.
///
/// Returns the screening's totals as a dict (the `summary` of `trajrisk screen --json`).
#[pyfunction]
#[pyo3(signature = (inputs, out, *, format = "highd", every_s = 1.0, predict = true, run = None, config = None, first_recording_id = None, progress = false))]
#[allow(clippy::too_many_arguments)]
pub fn screen_to_parquet<'py>(
    py: Python<'py>,
    inputs: &Bound<'py, PyAny>,
    out: PathBuf,
    format: &str,
    every_s: f64,
    predict: bool,
    run: Option<PathBuf>,
    config: Option<PathBuf>,
    first_recording_id: Option<i64>,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let inputs = paths_from(inputs, "inputs")?;
    let format = format_from(format)?;
    let file = RunFile::load(config.as_deref()).map_err(|e| lib_error(e.as_ref()))?;
    let result = compute(py, move || {
        let job = ScreenJob {
            format,
            inputs: &inputs,
            run_file: &file,
            run: run.as_deref(),
            predict,
            options: ScreenOptions {
                every_s,
                ..ScreenOptions::default()
            },
            out: &out,
            first_recording_id,
        };
        let bar = trajrisk::progress::Bar::new(!progress);
        let result = run_job(&job, &bar);
        bar.finish();
        result.map(|r| r.screen.summary)
    })?
    .map_err(|e| lib_error(e.as_ref()))?;
    pythonize::pythonize(py, &result).map_err(|e| crate::Error::new_err(format!("summary: {e}")))
}

/// The recordings under `inputs`, each as the list of its files (a highD recording's three
/// files, an NGSIM or CommonRoad file), in the order a screening of `inputs` reads them.
#[pyfunction]
#[pyo3(signature = (inputs, *, format = "highd"))]
pub fn screen_recordings(inputs: &Bound<'_, PyAny>, format: &str) -> PyResult<Vec<Vec<PathBuf>>> {
    let inputs = paths_from(inputs, "inputs")?;
    let format = format_from(format)?;
    let mut out: Vec<Vec<PathBuf>> = Vec::new();
    for input in &inputs {
        let found = match format {
            Format::Highd => trajrisk_data::highd::discover(input).map(|fs| {
                fs.iter()
                    .map(|f| f.all().iter().map(|p| p.to_path_buf()).collect())
                    .collect::<Vec<Vec<PathBuf>>>()
            }),
            Format::Ngsim => trajrisk_data::ngsim::discover(input)
                .map(|fs| fs.into_iter().map(|p| vec![p]).collect()),
            Format::Commonroad => trajrisk_data::commonroad::discover(input)
                .map(|fs| fs.into_iter().map(|p| vec![p]).collect()),
        }
        .map_err(|e| lib_error(&WithContext::new("finding the recordings", e)))?;
        out.extend(found);
    }
    // As the screening reads them: sorted, each recording once.
    out.sort();
    out.dedup();
    Ok(out)
}

/// The columns of the screening table: a list of dicts with name, type (int64, int16,
/// float64, utf8), nullable, unit and definition.
#[pyfunction]
pub fn screen_columns(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    pythonize::pythonize(py, &COLUMNS).map_err(|e| crate::Error::new_err(format!("columns: {e}")))
}
