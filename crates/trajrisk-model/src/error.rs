//! Errors of the model crate.

use std::path::PathBuf;

/// What can go wrong when training, saving, loading or predicting.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A safetensors file could not be written or parsed.
    #[error("{path}: safetensors: {message}")]
    Safetensors { path: PathBuf, message: String },
    /// A weights or checkpoint file does not match the model.
    #[error("{path}: tensor `{name}`: {problem}")]
    Tensor {
        path: PathBuf,
        name: String,
        problem: String,
    },
    /// A JSON or TOML file could not be parsed or written.
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    /// Sample arrays of the wrong shape or time protocol.
    #[error(transparent)]
    Input(#[from] crate::inputs::InputError),
    /// A sample cache could not be read.
    #[error(transparent)]
    Data(#[from] trajrisk_data::DataError),
    /// The run directory is not in the state the operation needs.
    #[error("{path}: {message}")]
    RunDir { path: PathBuf, message: String },
    /// A split has no samples.
    #[error("no {split} samples to {purpose}")]
    NoSamples {
        split: &'static str,
        purpose: &'static str,
    },
    /// The shared metrics rejected a prediction (wrong number of steps or horizons).
    #[error(transparent)]
    Metrics(#[from] trajrisk_core::metrics::MetricsError),
    /// Training produced a non-finite loss.
    #[error("non-finite training loss at epoch {epoch}, step {step}")]
    NonFinite { epoch: usize, step: usize },
    /// A file of a run directory changed since it was written (size or checksum).
    #[error(transparent)]
    Integrity(#[from] trajrisk_data::artefact::IntegrityError),
    /// A configuration value the network cannot use.
    #[error("{path}: {source}")]
    Config {
        path: PathBuf,
        #[source]
        source: crate::config::ConfigError,
    },
    /// A file holds a value that cannot be right (a zero scale, a NaN weight, ...).
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// Finite weights whose prediction overflows (weights far outside anything training
    /// produces); refused rather than scored as NaN.
    #[error(
        "{path}: the weights give a non-finite prediction for sample {sample}; they are unusable"
    )]
    NonFinitePrediction { path: PathBuf, sample: usize },
    /// A network with manoeuvre modes trained or scored on samples without labels.
    #[error(
        "the samples have no manoeuvre labels, which a network with `manoeuvres = \"{manoeuvres}\"` \
         needs to {purpose}; a cache written before the labels existed must be prepared again"
    )]
    NoManoeuvreLabels {
        manoeuvres: &'static str,
        purpose: &'static str,
    },
    /// Training was stopped on purpose (the test hook that simulates a kill).
    #[error("training aborted after {steps} steps")]
    Aborted { steps: usize },
}

impl ModelError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_owned(),
            source,
        }
    }
}
