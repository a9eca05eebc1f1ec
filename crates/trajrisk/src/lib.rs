//! trajrisk: highway trajectory prediction (a CSP-GAN-LSTM network) and a predictive collision
//! risk engine, as one library. This crate is the application layer that the `trajrisk`
//! command and the Python module `trajrisk` both stand on: a recorded scene predicted and
//! assessed, the run files, the model a caller uses, the results as typed views.
//!
//! - [`pipeline`]: one recorded scene, where data, model and risk meet (context, batched
//!   prediction, risk scene, mean and uncertainty-aware risk);
//! - [`runs`]: thread pool, caches, run configurations, predictors, the one training call and
//!   the one scoring call, which model a caller uses (a run directory or a shipped one);
//! - [`config`]: run configurations (one TOML file, a table per crate);
//! - [`decision`], [`view`]: the results as they leave the program (typed serde structs);
//! - [`progress`]: progress bars and epoch lines, in one style;
//! - [`screen`]: surrogate safety measures and predictive risk for every vehicle of whole
//!   recordings, as a Parquet table.
//!
//! The layers underneath are re-exported whole ([`core`], [`data`], [`model`], [`risk`]), with
//! the types most callers start from at the top:
//!
//! ```no_run
//! use trajrisk::{ModelSource, RiskConfig, assess};
//!
//! let mut predictor = ModelSource::from_arg(None).predictor(64)?;
//! # let _ = (&mut predictor, RiskConfig::default(), assess);
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod config;
pub mod decision;
pub mod pipeline;
pub mod progress;
pub mod replay;
pub mod runs;
pub mod screen;
pub mod view;

/// Shared vocabulary: states, tracks, recordings, predictions, scenes, metrics.
pub use trajrisk_core as core;
/// Readers, smoothing, windows, features, splits, the sample cache, baselines.
pub use trajrisk_data as data;
/// The network: training, calibration, checkpoints, inference, the shipped models.
pub use trajrisk_model as model;
/// The risk engine: candidates, TTC, risk maps, the decision.
pub use trajrisk_risk as risk;

pub use config::RunFile;
pub use decision::DecisionJson;
pub use pipeline::{
    PipelineError, PredictedScene, SceneOptions, UncertainAssessment, assess_uncertain,
    predict_scene,
};
pub use runs::ModelSource;
pub use trajrisk_core::scene::Scene;
pub use trajrisk_core::{Prediction, Recording, TimeProtocol, VehicleState};
pub use trajrisk_data::DataConfig;
pub use trajrisk_model::predictor::Predictor;
pub use trajrisk_risk::{Assessment, RiskConfig, assess};
pub use view::AssessJson;
