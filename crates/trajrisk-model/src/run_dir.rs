//! A run directory's files, read and written with their checksums: the resolved
//! configuration, the normalisation, the weights, the checkpoint a resumed run continues from
//! (and the training state in its metadata), the metrics log. The files and the guarantees
//! are listed in [`crate::train`].

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::artefact::{read_verified, write_recorded};
use crate::checkpoint::{Loaded, NamedBuffer, serialize, write_atomic};
use crate::config::{ModelConfig, RunConfig};
use crate::error::ModelError;
use crate::inputs::Normalization;
use crate::model::CspGanLstm;
use crate::optim::Adam;
use crate::params::TensorSpec;
use crate::train::EpochMetrics;

/// File names inside a run directory.
pub mod files {
    /// Resolved configuration.
    pub const CONFIG: &str = "config.toml";
    /// Input and target normalisation.
    pub const NORMALIZATION: &str = "normalization.json";
    /// Best weights.
    pub const WEIGHTS: &str = "model.safetensors";
    /// Resumable state.
    pub const CHECKPOINT: &str = "checkpoint.safetensors";
    /// Per-epoch metrics.
    pub const METRICS: &str = "metrics.jsonl";
}

/// Training state saved in the checkpoint's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct TrainState {
    pub(crate) next_epoch: usize,
    pub(crate) adam_step: u64,
    /// ChaCha word position of the shuffling RNG, as a decimal string (u128).
    pub(crate) rng_word_pos: String,
    pub(crate) best_val: f64,
    pub(crate) epochs_since_best: usize,
    /// Phase the next epoch belongs to (0 RMSE, 1 NLL, 2 done).
    pub(crate) phase: usize,
    /// Epochs finished in the current phase.
    pub(crate) phase_epochs_done: usize,
}

/// Seed offset of the shuffling stream, so that it differs from the initialisation stream.
pub(crate) const SHUFFLE_STREAM: u64 = 0x5eed_5eed_5eed_5eed;

pub(crate) fn format_err(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Reads a run's resolved configuration (checksum checked, sizes within the limits).
pub fn read_config(run: &Path) -> Result<RunConfig, ModelError> {
    let path = run.join(files::CONFIG);
    let bytes = read_verified(run, files::CONFIG)?;
    let text = String::from_utf8(bytes).map_err(|e| format_err(&path, e))?;
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| format_err(&path, e))?;
    // A run written before a field existed trained with the paper's value of it, whatever
    // today's default.
    if let Some(model) = table.get_mut("model").and_then(toml::Value::as_table_mut) {
        for (key, paper) in [
            ("min_sigma_m", toml::Value::Float(0.0)),
            ("target_scale", toml::Value::String("per_step".to_owned())),
            ("target", toml::Value::String("position".to_owned())),
        ] {
            model.entry(key).or_insert(paper);
        }
    }
    let config: RunConfig = table.try_into().map_err(|e| format_err(&path, e))?;
    config
        .validate()
        .map_err(|source| ModelError::Config { path, source })?;
    Ok(config)
}

/// Reads a run's normalisation (checksum checked) and checks it against the model's
/// configuration: a zero, negative or non-finite scale is refused here rather than turning
/// into NaN predictions.
pub fn read_normalization(run: &Path, config: &ModelConfig) -> Result<Normalization, ModelError> {
    let path = run.join(files::NORMALIZATION);
    let bytes = read_verified(run, files::NORMALIZATION)?;
    let norm: Normalization = serde_json::from_slice(&bytes).map_err(|e| format_err(&path, e))?;
    norm.validate(config)
        .map_err(|message| ModelError::Invalid { path, message })?;
    Ok(norm)
}

/// Reads weights (`model.safetensors` or a checkpoint of a run directory) into a fresh flat
/// buffer: checksum checked, every tensor present with its shape, no tensor the model does not
/// have, every weight finite.
pub fn read_weights(path: &Path, model: &CspGanLstm) -> Result<Vec<f32>, ModelError> {
    let loaded = read_loaded(path)?;
    let mut params = vec![0.0; model.num_params()];
    loaded.fill(model.tensor_specs(), "", &mut params)?;
    if path.file_name().is_some_and(|n| n == files::WEIGHTS) {
        loaded.check_no_extra(model.tensor_specs(), &[""])?;
    }
    Ok(params)
}

/// Reads a safetensors file of a run directory, checking it against the run's checksums.
pub(crate) fn read_loaded(path: &Path) -> Result<Loaded, ModelError> {
    let (run, name) = match (path.parent(), path.file_name()) {
        (Some(run), Some(name)) => (run, name.to_string_lossy()),
        _ => {
            return Err(ModelError::RunDir {
                path: path.to_owned(),
                message: "not a file in a run directory".to_owned(),
            });
        }
    };
    let run = if run.as_os_str().is_empty() {
        Path::new(".")
    } else {
        run
    };
    Loaded::from_bytes(read_verified(run, &name)?, path)
}

/// Reads the weights and normalisation a fine-tuning run starts from (`train --init DIR`):
/// the finished run `init` must have the same model configuration as `config`, time protocol
/// included; the error names both runs and what differs.
pub fn read_init(
    init: &Path,
    run: &Path,
    config: &ModelConfig,
) -> Result<(Normalization, Vec<f32>), ModelError> {
    let saved = read_config(init)?;
    let theirs = saved.model.protocol();
    let ours = config.protocol();
    if !theirs.same_as(&ours) {
        return Err(ModelError::RunDir {
            path: init.to_owned(),
            message: format!(
                "cannot initialise {} from it: its time protocol is {theirs}, this run's is {ours}",
                run.display()
            ),
        });
    }
    if &saved.model != config {
        return Err(ModelError::RunDir {
            path: init.to_owned(),
            message: format!(
                "cannot initialise {} from it: its [model] configuration differs from this run's",
                run.display()
            ),
        });
    }
    let norm = read_normalization(init, config)?;
    let params = read_weights(&init.join(files::WEIGHTS), &CspGanLstm::new(config))?;
    Ok((norm, params))
}

/// The state a resumed run continues from.
#[derive(Debug, Clone)]
pub struct Resumed {
    /// The normalisation the run was started with.
    pub norm: Normalization,
    /// Weights after the last finished epoch.
    pub params: Vec<f32>,
    /// Adam's state.
    pub adam: Adam,
    /// The shuffling RNG, positioned after the last finished epoch.
    pub(crate) rng: ChaCha8Rng,
    pub(crate) state: TrainState,
}

/// Reads and checks everything `train --resume` continues from: the saved configuration
/// (which must equal `config`), the normalisation and `checkpoint.safetensors` (checksums,
/// every tensor with its shape and nothing else, finite weights and moments, a consistent
/// training state). Nothing is written, so a bad checkpoint leaves the run as it was.
pub fn read_checkpoint(run: &Path, config: &RunConfig) -> Result<Resumed, ModelError> {
    let saved = read_config(run)?;
    if &saved != config {
        return Err(ModelError::RunDir {
            path: run.to_owned(),
            message: "the configuration differs from the one the run was started with".to_owned(),
        });
    }
    let norm = read_normalization(run, &config.model)?;
    let ckpt_path = run.join(files::CHECKPOINT);
    let model = CspGanLstm::new(&config.model);
    let specs = model.tensor_specs();
    let n_params = model.num_params();
    let loaded = read_loaded(&ckpt_path)?;
    let prefixes = ["", "adam.exp_avg.", "adam.exp_avg_sq."];
    loaded.check_no_extra(specs, &prefixes)?;
    let meta = loaded.metadata()?;
    let state: TrainState =
        serde_json::from_str(meta.get("train_state").map(String::as_str).unwrap_or(""))
            .map_err(|e| format_err(&ckpt_path, format!("train_state: {e}")))?;
    if state.phase > 2 || state.best_val.is_nan() {
        return Err(ModelError::Invalid {
            path: ckpt_path,
            message: format!("train_state: impossible state {state:?}"),
        });
    }
    let mut params = vec![0.0; n_params];
    loaded.fill(specs, prefixes[0], &mut params)?;
    let tc = &config.train;
    let mut adam = Adam::new(tc.adam, n_params);
    loaded.fill(specs, prefixes[1], &mut adam.m)?;
    loaded.fill(specs, prefixes[2], &mut adam.v)?;
    if let Some(k) = adam.v.iter().position(|&v| v < 0.0) {
        return Err(ModelError::Invalid {
            path: ckpt_path,
            message: format!("adam.exp_avg_sq: element {k} is negative"),
        });
    }
    adam.step = state.adam_step;
    let mut rng = ChaCha8Rng::seed_from_u64(tc.seed ^ SHUFFLE_STREAM);
    let pos: u128 = state
        .rng_word_pos
        .parse()
        .map_err(|e| format_err(&ckpt_path, format!("train_state.rng_word_pos: {e}")))?;
    rng.set_word_pos(pos);
    Ok(Resumed {
        norm,
        params,
        adam,
        rng,
        state,
    })
}

pub(crate) fn weights_metadata(config: &RunConfig) -> HashMap<String, String> {
    HashMap::from([
        ("format".to_owned(), "trajrisk-model".to_owned()),
        ("architecture".to_owned(), "csp-gan-lstm".to_owned()),
        (
            "config".to_owned(),
            serde_json::to_string(config).unwrap_or_default(),
        ),
    ])
}

/// Writes `params` as the run's kept weights (`model.safetensors`).
pub(crate) fn write_weights(
    run: &Path,
    config: &RunConfig,
    specs: &[TensorSpec],
    params: &[f32],
) -> Result<(), ModelError> {
    let bytes = serialize(
        &run.join(files::WEIGHTS),
        specs,
        &[NamedBuffer {
            prefix: "",
            flat: params,
        }],
        weights_metadata(config),
    )?;
    write_recorded(run, files::WEIGHTS, &bytes)
}

/// Writes the state after a finished epoch (`checkpoint.safetensors`): the weights, Adam's
/// moments and, in the metadata, the training state.
pub(crate) fn write_checkpoint(
    run: &Path,
    config: &RunConfig,
    specs: &[TensorSpec],
    params: &[f32],
    adam: &Adam,
    state: &TrainState,
) -> Result<(), ModelError> {
    let ckpt_path = run.join(files::CHECKPOINT);
    let mut meta = weights_metadata(config);
    meta.insert(
        "train_state".to_owned(),
        serde_json::to_string(state).map_err(|e| format_err(&ckpt_path, e))?,
    );
    let bytes = serialize(
        &ckpt_path,
        specs,
        &[
            NamedBuffer {
                prefix: "",
                flat: params,
            },
            NamedBuffer {
                prefix: "adam.exp_avg.",
                flat: &adam.m,
            },
            NamedBuffer {
                prefix: "adam.exp_avg_sq.",
                flat: &adam.v,
            },
        ],
        meta,
    )?;
    write_recorded(run, files::CHECKPOINT, &bytes)
}

pub(crate) fn append_metrics(path: &Path, m: &EpochMetrics) -> Result<(), ModelError> {
    let line = serde_json::to_string(m).map_err(|e| format_err(path, e))?;
    let mut f = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| ModelError::io(path, e))?;
    writeln!(f, "{line}").map_err(|e| ModelError::io(path, e))?;
    f.sync_all().map_err(|e| ModelError::io(path, e))
}

/// Drops metric lines of epochs at or after `next_epoch` (written before a kill that came
/// before their checkpoint).
pub(crate) fn truncate_metrics(path: &Path, next_epoch: usize) -> Result<(), ModelError> {
    if !path.exists() {
        return Ok(());
    }
    let text = fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
    let kept: String = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<EpochMetrics>(l)
                .map(|m| m.epoch < next_epoch)
                .unwrap_or(false)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    write_atomic(path, kept.as_bytes())
}
