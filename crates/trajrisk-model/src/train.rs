//! Training: RMSE pre-training epochs, then NLL epochs (eqs. 3-4), Adam, early stopping on the
//! validation split, a checkpoint per epoch, and `--resume` that ends bit-identical to an
//! uninterrupted run.
//!
//! A run directory holds:
//! - `config.toml`: the resolved [`RunConfig`]; its `[model]` `step_s`, `history_len` and
//!   `future_len` are the time protocol the run was trained on (training refuses a cache of
//!   another, so the record is the cache's protocol), which scoring and prediction require;
//! - `normalization.json`: the [`Normalization`] fitted on the training split;
//! - `model.safetensors`: the weights with the best validation loss of the last phase so far;
//! - `checkpoint.safetensors`: the state after the last finished epoch (weights, Adam moments,
//!   shuffling RNG position, early-stopping state);
//! - `metrics.jsonl`: one [`EpochMetrics`] line per finished epoch;
//! - `calibration.json`: the per-step law of the kept weights (a Student t's axis ratio, scale
//!   and degrees of freedom, or a Gaussian's variance scale), fitted on the
//!   validation split when training ends ([`crate::calibration`]);
//! - `checksums.json`: size and xxh3-128 of every file above but the metrics log, checked
//!   whenever the run is loaded ([`crate::artefact`]); impossible values (a non-positive scale,
//!   a NaN weight, a size beyond the limits of [`crate::config`]) are refused on load too.
//!
//! The kept weights (`model.safetensors`) are those of the epoch with the best validation loss
//! of the last phase; in the NLL phase an epoch is kept only when its validation NLL beats
//! that of the weights kept before it, the RMSE phase's best included.
//!
//! Determinism: the initial weights and the shuffling come from `train.seed`; shards have a
//! fixed size (see [`crate::engine`]), so the weights do not depend on the thread count. A
//! resumed run restarts the interrupted epoch from the checkpoint; every epoch is a pure
//! function of the checkpoint before it, so the final weights equal those of a run that was
//! never interrupted.

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use trajrisk_core::{HorizonMetrics, MetricsAccumulator};

use crate::artefact::{read_verified, write_recorded};
use crate::calibration::{Calibration, CalibrationFit, ScaleRule};
use crate::checkpoint::{Loaded, NamedBuffer, serialize, write_atomic};
use crate::config::{ModelConfig, RunConfig};
use crate::engine::Engine;
use crate::error::ModelError;
use crate::inputs::{Normalization, SampleArrays};
use crate::model::{CspGanLstm, LossKind};
use crate::optim::Adam;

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

/// One line of `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch index over the whole run, from 0.
    pub epoch: usize,
    /// Loss of this epoch's phase.
    pub phase: LossKind,
    /// Mean training loss over the epoch's batches.
    pub train_loss: f64,
    /// Mean validation loss of the phase's kind.
    pub val_loss: f64,
    /// Validation RMSE at the reported horizons, m.
    pub val_rmse_m: Vec<f64>,
    /// Validation NLL at the reported horizons.
    pub val_nll: Vec<f64>,
    /// Validation 1-σ coverage at the reported horizons (calibrated: 0.393).
    #[serde(default)]
    pub val_coverage_1sigma: Vec<f64>,
    /// Validation 2-σ coverage at the reported horizons (calibrated: 0.865).
    #[serde(default)]
    pub val_coverage_2sigma: Vec<f64>,
    /// True when this epoch improved the phase's best validation loss (weights saved).
    pub improved: bool,
    /// Training samples per second over the epoch (wall clock).
    pub samples_per_s: f64,
}

/// Training state saved in the checkpoint's metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct TrainState {
    next_epoch: usize,
    adam_step: u64,
    /// ChaCha word position of the shuffling RNG, as a decimal string (u128).
    rng_word_pos: String,
    best_val: f64,
    epochs_since_best: usize,
    /// Phase the next epoch belongs to (0 RMSE, 1 NLL, 2 done).
    phase: usize,
    /// Epochs finished in the current phase.
    phase_epochs_done: usize,
}

/// Seed offset of the shuffling stream, so that it differs from the initialisation stream.
const SHUFFLE_STREAM: u64 = 0x5eed_5eed_5eed_5eed;

/// Samples and their split indices.
#[derive(Debug, Clone)]
pub struct TrainData<'a> {
    /// All samples.
    pub arrays: SampleArrays<'a>,
    /// Training sample indices.
    pub train: Vec<usize>,
    /// Validation sample indices.
    pub val: Vec<usize>,
    /// The `[data]` the samples were made with (a cache's manifest), recorded in the run's
    /// `config.toml` so that prediction from recordings makes its inputs the same way.
    pub inputs: Option<trajrisk_data::DataConfig>,
}

/// `config` with the samples' `[data]` recorded: theirs when `config` states none, and a
/// stated one must smooth as they were smoothed (a fine-tuning or resumed run on samples of
/// another history estimator would mix two kinds of input).
fn with_inputs(
    run: &Path,
    config: &RunConfig,
    data: &TrainData<'_>,
) -> Result<RunConfig, ModelError> {
    let mut out = config.clone();
    match (&config.data, &data.inputs) {
        (None, inputs) => out.data.clone_from(inputs),
        (Some(stated), Some(samples)) if stated.smoothing != samples.smoothing => {
            return Err(ModelError::RunDir {
                path: run.join(files::CONFIG),
                message: format!(
                    "the configuration's [data.smoothing] ({:?}) is not the one the samples \
                     were made with ({:?})",
                    stated.smoothing, samples.smoothing
                ),
            });
        }
        (Some(_), _) => {}
    }
    Ok(out)
}

/// Receives progress; the CLI draws a progress bar with it.
pub trait Progress {
    /// An epoch starts with `batches` batches.
    fn epoch_start(&mut self, _epoch: usize, _phase: LossKind, _batches: usize) {}
    /// A batch finished; `loss` is the running mean over the epoch.
    fn batch(&mut self, _done: usize, _samples_per_s: f64, _loss: f64) {}
    /// An epoch finished.
    fn epoch_end(&mut self, _metrics: &EpochMetrics) {}
}

/// A [`Progress`] that reports nothing.
#[derive(Debug, Default)]
pub struct Silent;
impl Progress for Silent {}

/// Options of one training invocation (not part of the run's configuration).
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Start a fresh run from the weights and normalisation of this finished run directory
    /// (fine-tuning) instead of a random initialisation; its model configuration, time
    /// protocol included, must equal this run's. Ignored when resuming from a checkpoint.
    pub init: Option<std::path::PathBuf>,
    /// Test hook: fail with [`ModelError::Aborted`] after this many optimiser steps in this
    /// invocation, as if the process had been killed.
    pub abort_after_steps: Option<usize>,
}

/// What a finished training run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// Epochs run over the whole run (including before a resume).
    pub epochs: usize,
    /// Best validation loss of the last phase.
    pub best_val: f64,
    /// The law fitted on the validation split (also in `calibration.json`).
    pub calibration: Calibration,
}

fn format_err(path: &Path, e: impl std::fmt::Display) -> ModelError {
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
    let config: RunConfig = toml::from_str(&text).map_err(|e| format_err(&path, e))?;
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
fn read_loaded(path: &Path) -> Result<Loaded, ModelError> {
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
    rng: ChaCha8Rng,
    state: TrainState,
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

fn weights_metadata(config: &RunConfig) -> HashMap<String, String> {
    HashMap::from([
        ("format".to_owned(), "trajrisk-model".to_owned()),
        ("architecture".to_owned(), "csp-gan-lstm".to_owned()),
        (
            "config".to_owned(),
            serde_json::to_string(config).unwrap_or_default(),
        ),
    ])
}

fn shuffle(indices: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..indices.len()).rev() {
        let j = rng.random_range(0..=i);
        indices.swap(i, j);
    }
}

/// Scores `indices` with the shared metrics (RMSE, NLL and coverage per horizon, ADE, FDE),
/// with the Gaussians scaled by `calibration` when given.
pub fn evaluate(
    engine: &mut Engine,
    params: &[f32],
    norm: &Normalization,
    arrays: &SampleArrays<'_>,
    indices: &[usize],
    calibration: Option<&Calibration>,
) -> Result<HorizonMetrics, ModelError> {
    let config = engine.model.config.clone();
    let f = config.future_len;
    let horizons: Vec<f64> = [1.0, 2.0, 3.0, 4.0, 5.0]
        .into_iter()
        .filter(|h| *h <= f as f64 * config.step_s + 1e-9)
        .collect();
    let mut acc = MetricsAccumulator::new(config.step_s, f, &horizons)?;
    let fut = arrays.fut.ok_or(ModelError::NoSamples {
        split: "labelled",
        purpose: "evaluate",
    })?;
    let mut truth = vec![[0.0f64; 2]; f];
    let mut gaussians = Vec::with_capacity(f);
    let tails: Vec<trajrisk_core::Tail> = match calibration {
        Some(c) => (0..f).map(|k| c.tail(k)).collect(),
        None => Vec::new(),
    };
    let mut failure = None;
    for batch in indices.chunks(engine.max_batch()) {
        engine.forward_visit(params, norm, arrays, batch, |model, ws, idx| {
            for (row, &i) in idx.iter().enumerate() {
                gaussians.clear();
                for (k, t) in truth.iter_mut().enumerate() {
                    *t = [fut[(i * f + k) * 2] as f64, fut[(i * f + k) * 2 + 1] as f64];
                    let g = model.gaussian(ws, row, k);
                    gaussians.push(match calibration {
                        Some(c) => c.apply(k, g),
                        None => g,
                    });
                }
                if !gaussians.iter().all(gaussian_is_finite) {
                    // The caller knows which file the weights came from and fills it in.
                    failure.get_or_insert(ModelError::NonFinitePrediction {
                        path: std::path::PathBuf::new(),
                        sample: i,
                    });
                } else if let Err(e) = acc.add_law(&gaussians, &tails, &truth) {
                    failure.get_or_insert(e.into());
                }
            }
        });
    }
    if let Some(e) = failure {
        return Err(e);
    }
    Ok(acc.finish())
}

/// True when every parameter of a predicted Gaussian is a finite number.
pub(crate) fn gaussian_is_finite(g: &trajrisk_core::Gaussian2) -> bool {
    [g.mu_x_m, g.mu_y_m, g.sigma_x_m, g.sigma_y_m, g.rho]
        .iter()
        .all(|v| v.is_finite())
}

fn phase_kind(phase: usize) -> LossKind {
    if phase == 0 {
        LossKind::Rmse
    } else {
        LossKind::Nll
    }
}

/// Trains into `run` (created if needed). See the module docs for the files and guarantees.
pub fn train(
    run: &Path,
    config: &RunConfig,
    data: &TrainData<'_>,
    options: &TrainOptions,
    progress: &mut dyn Progress,
) -> Result<TrainSummary, ModelError> {
    config.validate().map_err(|source| ModelError::Config {
        path: run.join(files::CONFIG),
        source,
    })?;
    let mut recorded = with_inputs(run, config, data)?;
    // A run begun before inputs were recorded continues without the record it started with.
    if options.resume
        && run.join(files::CHECKPOINT).exists()
        && read_config(run).is_ok_and(|saved| saved.data.is_none())
    {
        recorded.data = None;
    }
    let config = &recorded;
    data.arrays.validate()?;
    data.arrays.check_config(&config.model)?;
    let tc = &config.train;
    let stride = tc.train_stride.max(1);
    let mut train_idx: Vec<usize> = data.train.iter().copied().step_by(stride).collect();
    if let Some(cap) = tc.max_train_samples {
        train_idx.truncate(cap);
    }
    let mut val_idx = data.val.clone();
    if let Some(cap) = tc.max_val_samples {
        val_idx.truncate(cap);
    }
    if train_idx.is_empty() {
        return Err(ModelError::NoSamples {
            split: "train",
            purpose: "train on",
        });
    }
    if val_idx.is_empty() {
        return Err(ModelError::NoSamples {
            split: "val",
            purpose: "stop early on",
        });
    }
    fs::create_dir_all(run).map_err(|e| ModelError::io(run, e))?;
    let ckpt_path = run.join(files::CHECKPOINT);
    let weights_path = run.join(files::WEIGHTS);
    let metrics_path = run.join(files::METRICS);

    let mut engine = Engine::new(&config.model, tc.batch_size, tc.shard_size);
    let specs = engine.model.tensor_specs().to_vec();
    let n_params = engine.model.num_params();
    let (norm, mut params, mut adam, mut rng, mut state) = if options.resume && ckpt_path.exists() {
        let saved = read_config(run)?;
        // A cache of another time protocol is named as such, not as a changed configuration.
        saved
            .model
            .protocol()
            .check_data(&data.arrays.protocol())
            .map_err(crate::inputs::InputError::from)?;
        let r = read_checkpoint(run, config)?;
        truncate_metrics(&metrics_path, r.state.next_epoch)?;
        (r.norm, r.params, r.adam, r.rng, r.state)
    } else {
        if ckpt_path.exists() {
            return Err(ModelError::RunDir {
                path: run.to_owned(),
                message: "already holds a checkpoint: pass --resume or choose a new directory"
                    .to_owned(),
            });
        }
        // A fine-tuning run keeps the normalisation its initial weights were trained with.
        let init = match &options.init {
            Some(dir) => Some(read_init(dir, run, &config.model)?),
            None => None,
        };
        let (norm, params) = match init {
            Some((norm, params)) => (norm, params),
            None => (
                Normalization::fit(&data.arrays, &train_idx, &config.model),
                engine.model.init_params(tc.seed),
            ),
        };
        let toml_text =
            toml::to_string(config).map_err(|e| format_err(&run.join(files::CONFIG), e))?;
        write_recorded(run, files::CONFIG, toml_text.as_bytes())?;
        let norm_text = serde_json::to_string_pretty(&norm)
            .map_err(|e| format_err(&run.join(files::NORMALIZATION), e))?;
        write_recorded(run, files::NORMALIZATION, norm_text.as_bytes())?;
        if metrics_path.exists() {
            fs::remove_file(&metrics_path).map_err(|e| ModelError::io(&metrics_path, e))?;
        }
        let adam = Adam::new(tc.adam, n_params);
        // The shuffling stream is separate from the initialisation stream.
        let rng = ChaCha8Rng::seed_from_u64(tc.seed ^ SHUFFLE_STREAM);
        let state = TrainState {
            next_epoch: 0,
            adam_step: 0,
            rng_word_pos: "0".to_owned(),
            best_val: f64::INFINITY,
            epochs_since_best: 0,
            phase: 0,
            phase_epochs_done: 0,
        };
        (norm, params, adam, rng, state)
    };
    let phase_epochs = [tc.rmse_epochs, tc.nll_epochs];
    let mut steps_this_call = 0usize;
    let mut last_phase_best = state.best_val;
    loop {
        if state.phase >= 2 {
            break;
        }
        if state.phase_epochs_done >= phase_epochs[state.phase]
            || state.epochs_since_best >= tc.patience.max(1)
        {
            // Phase finished (budget spent or early stop): move to the next one.
            if state.best_val.is_finite() {
                last_phase_best = state.best_val;
            }
            state.phase += 1;
            state.phase_epochs_done = 0;
            state.epochs_since_best = 0;
            // The NLL phase has to beat the validation NLL of the weights kept so far (the
            // RMSE phase's best, whose sigmas are the untrained head's): an NLL epoch that
            // makes the sigmas worse is never kept.
            state.best_val = if state.phase == 1 && weights_path.exists() {
                let kept = read_weights(&weights_path, &engine.model)?;
                engine.mean_loss(&kept, &norm, &data.arrays, &val_idx, LossKind::Nll)
            } else {
                f64::INFINITY
            };
            continue;
        }
        let kind = phase_kind(state.phase);
        adam.config.lr = match (kind, tc.nll_lr) {
            (LossKind::Nll, Some(lr)) => lr,
            _ => tc.adam.lr,
        };
        let epoch = state.next_epoch;
        let mut order = train_idx.clone();
        shuffle(&mut order, &mut rng);
        let batches = order.len().div_ceil(tc.batch_size);
        progress.epoch_start(epoch, kind, batches);
        let start = Instant::now();
        let mut loss_sum = 0.0;
        for (b, batch) in order.chunks(tc.batch_size).enumerate() {
            let report = engine.train_step(
                &mut params,
                &mut adam,
                &norm,
                &data.arrays,
                batch,
                kind,
                tc.grad_clip_norm,
            );
            if !report.loss.is_finite() {
                return Err(ModelError::NonFinite { epoch, step: b });
            }
            loss_sum += report.loss * batch.len() as f64;
            steps_this_call += 1;
            let done = ((b + 1) * tc.batch_size).min(order.len());
            progress.batch(
                b + 1,
                done as f64 / start.elapsed().as_secs_f64().max(1e-9),
                loss_sum / done as f64,
            );
            if options.abort_after_steps == Some(steps_this_call) {
                return Err(ModelError::Aborted {
                    steps: steps_this_call,
                });
            }
        }
        let samples_per_s = order.len() as f64 / start.elapsed().as_secs_f64().max(1e-9);
        let val_loss = engine.mean_loss(&params, &norm, &data.arrays, &val_idx, kind);
        let val = evaluate(&mut engine, &params, &norm, &data.arrays, &val_idx, None)?;
        let improved = val_loss < state.best_val;
        if improved {
            state.best_val = val_loss;
            state.epochs_since_best = 0;
            let bytes = serialize(
                &weights_path,
                &specs,
                &[NamedBuffer {
                    prefix: "",
                    flat: &params,
                }],
                weights_metadata(config),
            )?;
            write_recorded(run, files::WEIGHTS, &bytes)?;
        } else {
            state.epochs_since_best += 1;
        }
        let metrics = EpochMetrics {
            epoch,
            phase: kind,
            train_loss: loss_sum / order.len() as f64,
            val_loss,
            val_rmse_m: val.rmse_m.clone(),
            val_nll: val.nll.clone().unwrap_or_default(),
            val_coverage_1sigma: val.coverage_1sigma.clone().unwrap_or_default(),
            val_coverage_2sigma: val.coverage_2sigma.clone().unwrap_or_default(),
            improved,
            samples_per_s,
        };
        append_metrics(&metrics_path, &metrics)?;
        progress.epoch_end(&metrics);
        state.next_epoch = epoch + 1;
        state.phase_epochs_done += 1;
        state.adam_step = adam.step;
        state.rng_word_pos = rng.get_word_pos().to_string();
        let mut meta = weights_metadata(config);
        meta.insert(
            "train_state".to_owned(),
            serde_json::to_string(&state).map_err(|e| format_err(&ckpt_path, e))?,
        );
        let bytes = serialize(
            &ckpt_path,
            &specs,
            &[
                NamedBuffer {
                    prefix: "",
                    flat: &params,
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
        write_recorded(run, files::CHECKPOINT, &bytes)?;
    }
    // Variance calibration of the kept weights on the whole validation split (one forward
    // pass; `max_val_samples` only caps the per-epoch validation).
    let kept = read_weights(&weights_path, &engine.model)?;
    let calibration = fit_calibration(
        &mut engine,
        &kept,
        &norm,
        &data.arrays,
        &data.val,
        ScaleRule {
            law: tc.calibration_law,
            min_variance_scale: tc.calibration_min_variance_scale,
            confidence_z: tc.calibration_confidence_z,
        },
    )?;
    calibration.write(run)?;
    Ok(TrainSummary {
        epochs: state.next_epoch,
        best_val: last_phase_best,
        calibration,
    })
}

/// Fits the per-step law of `params` on `indices` by `rule` (see
/// [`crate::calibration`]).
pub fn fit_calibration(
    engine: &mut Engine,
    params: &[f32],
    norm: &Normalization,
    arrays: &SampleArrays<'_>,
    indices: &[usize],
    rule: ScaleRule,
) -> Result<Calibration, ModelError> {
    let f = engine.model.config.future_len;
    let step_s = engine.model.config.step_s;
    let fut = arrays.fut.ok_or(ModelError::NoSamples {
        split: "labelled",
        purpose: "calibrate on",
    })?;
    let mut fit = CalibrationFit::new(f);
    let mut truth = vec![[0.0f64; 2]; f];
    let mut gaussians = Vec::with_capacity(f);
    for batch in indices.chunks(engine.max_batch()) {
        engine.forward_visit(params, norm, arrays, batch, |model, ws, idx| {
            for (row, &i) in idx.iter().enumerate() {
                gaussians.clear();
                for (k, t) in truth.iter_mut().enumerate() {
                    *t = [fut[(i * f + k) * 2] as f64, fut[(i * f + k) * 2 + 1] as f64];
                    gaussians.push(model.gaussian(ws, row, k));
                }
                fit.add(&gaussians, &truth);
            }
        });
    }
    fit.finish("val", step_s, rule)
        .ok_or(ModelError::NoSamples {
            split: "val",
            purpose: "calibrate on (or their errors are not finite)",
        })
}

fn append_metrics(path: &Path, m: &EpochMetrics) -> Result<(), ModelError> {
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
fn truncate_metrics(path: &Path, next_epoch: usize) -> Result<(), ModelError> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ModelConfig, TrainConfig};
    use crate::synthetic::OwnedSamples;

    fn tiny_run() -> (RunConfig, OwnedSamples) {
        let model = ModelConfig::tiny();
        let samples = OwnedSamples::highway(40, model.history_len, model.future_len, 3);
        let config = RunConfig {
            model,
            train: TrainConfig {
                batch_size: 8,
                shard_size: 4,
                rmse_epochs: 2,
                nll_epochs: 2,
                patience: 5,
                ..TrainConfig::default()
            },
            data: None,
        };
        (config, samples)
    }

    fn data(s: &OwnedSamples) -> TrainData<'_> {
        TrainData {
            arrays: s.arrays(),
            train: (0..32).collect(),
            val: (32..40).collect(),
            inputs: None,
        }
    }

    #[test]
    fn resumed_run_ends_with_the_same_weights() {
        let (config, samples) = tiny_run();
        let straight = tempfile::tempdir().unwrap();
        let summary = train(
            straight.path(),
            &config,
            &data(&samples),
            &TrainOptions::default(),
            &mut Silent,
        )
        .unwrap();
        assert_eq!(summary.epochs, 4);
        let interrupted = tempfile::tempdir().unwrap();
        // Killed mid-epoch 1 (4 batches per epoch), then in epoch 2, then resumed to the end.
        for (resume, abort) in [(false, Some(6)), (true, Some(3)), (true, None)] {
            let opts = TrainOptions {
                resume,
                abort_after_steps: abort,
                ..TrainOptions::default()
            };
            let result = train(
                interrupted.path(),
                &config,
                &data(&samples),
                &opts,
                &mut Silent,
            );
            match abort {
                Some(_) => assert!(matches!(result, Err(ModelError::Aborted { .. }))),
                None => assert_eq!(result.unwrap().epochs, 4),
            }
        }
        let model = CspGanLstm::new(&config.model);
        for file in [files::WEIGHTS, files::CHECKPOINT] {
            let a = read_weights(&straight.path().join(file), &model).unwrap();
            let b = read_weights(&interrupted.path().join(file), &model).unwrap();
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{file} differs"
            );
        }
        let lines = |d: &Path| {
            fs::read_to_string(d.join(files::METRICS))
                .unwrap()
                .lines()
                .count()
        };
        assert_eq!(lines(straight.path()), 4);
        assert_eq!(lines(interrupted.path()), 4);
        // A second fresh start into a used directory is refused.
        assert!(matches!(
            train(
                straight.path(),
                &config,
                &data(&samples),
                &TrainOptions::default(),
                &mut Silent
            ),
            Err(ModelError::RunDir { .. })
        ));
    }

    #[test]
    fn a_run_started_from_another_runs_weights_starts_from_exactly_those() {
        let (config, samples) = tiny_run();
        let base = tempfile::tempdir().unwrap();
        train(
            base.path(),
            &config,
            &data(&samples),
            &TrainOptions::default(),
            &mut Silent,
        )
        .unwrap();
        let model = CspGanLstm::new(&config.model);
        let base_weights = read_weights(&base.path().join(files::WEIGHTS), &model).unwrap();
        // With a learning rate of 1e-30 no step moves a weight by more than about 1e-30 (Adam's
        // step is bounded by the rate): what the fine-tuned run keeps is what it started
        // from, which must be the base run's weights, not a fresh seed's.
        let mut frozen = config.clone();
        frozen.train.seed = 7;
        frozen.train.adam.lr = 1e-30;
        frozen.train.rmse_epochs = 1;
        frozen.train.nll_epochs = 0;
        let init = TrainOptions {
            init: Some(base.path().to_owned()),
            ..TrainOptions::default()
        };
        let tuned = tempfile::tempdir().unwrap();
        train(tuned.path(), &frozen, &data(&samples), &init, &mut Silent).unwrap();
        let kept = read_weights(&tuned.path().join(files::WEIGHTS), &model).unwrap();
        assert!(
            base_weights
                .iter()
                .zip(&kept)
                .all(|(a, b)| (a - b).abs() <= 1e-20)
        );
        let fresh = model.init_params(7);
        assert!(fresh.iter().zip(&kept).any(|(a, b)| (a - b).abs() > 1e-3));
        let norm = |d: &Path| fs::read_to_string(d.join(files::NORMALIZATION)).unwrap();
        assert_eq!(norm(base.path()), norm(tuned.path()));

        // Fine-tuning for real, killed and resumed, ends where an uninterrupted one does.
        let mut ft = config.clone();
        ft.train.adam.lr = 1e-3;
        let straight = tempfile::tempdir().unwrap();
        train(straight.path(), &ft, &data(&samples), &init, &mut Silent).unwrap();
        let resumed = tempfile::tempdir().unwrap();
        for (resume, abort) in [(false, Some(5)), (true, None)] {
            let opts = TrainOptions {
                resume,
                abort_after_steps: abort,
                ..init.clone()
            };
            let _ = train(resumed.path(), &ft, &data(&samples), &opts, &mut Silent);
        }
        let a = read_weights(&straight.path().join(files::WEIGHTS), &model).unwrap();
        let b = read_weights(&resumed.path().join(files::WEIGHTS), &model).unwrap();
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));

        // Another network or another time protocol is refused, naming both runs.
        for change in [0, 1] {
            let mut other = config.clone();
            if change == 0 {
                other.model.decoder_size += 1;
            } else {
                other.model.future_len -= 1;
            }
            let dir = tempfile::tempdir().unwrap();
            let shorter =
                OwnedSamples::highway(40, other.model.history_len, other.model.future_len, 3);
            let err = train(dir.path(), &other, &data(&shorter), &init, &mut Silent)
                .map(|_| ())
                .unwrap_err()
                .to_string();
            assert!(err.contains(&base.path().display().to_string()), "{err}");
            assert!(err.contains(&dir.path().display().to_string()), "{err}");
            let what = if change == 0 { "[model]" } else { "protocol" };
            assert!(err.contains(what), "{err}");
            assert!(
                !dir.path().join(files::CONFIG).exists(),
                "nothing written on refusal"
            );
        }
    }

    #[test]
    fn training_lowers_the_validation_error_and_writes_the_run_files() {
        let (mut config, samples) = tiny_run();
        config.train.adam.lr = 5e-3;
        config.train.rmse_epochs = 4;
        config.train.nll_epochs = 0;
        let dir = tempfile::tempdir().unwrap();
        train(
            dir.path(),
            &config,
            &data(&samples),
            &TrainOptions::default(),
            &mut Silent,
        )
        .unwrap();
        for f in [
            files::CONFIG,
            files::NORMALIZATION,
            files::WEIGHTS,
            files::CHECKPOINT,
            files::METRICS,
        ] {
            assert!(dir.path().join(f).exists(), "{f}");
        }
        let text = fs::read_to_string(dir.path().join(files::METRICS)).unwrap();
        let epochs: Vec<EpochMetrics> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert!(
            epochs.last().unwrap().val_loss < epochs[0].val_loss,
            "{epochs:?}"
        );
        assert_eq!(read_config(dir.path()).unwrap(), config);
    }

    #[test]
    fn kept_weights_have_the_best_validation_nll_and_are_calibrated() {
        let (mut config, samples) = tiny_run();
        config.train.adam.lr = 5e-3;
        let d = data(&samples);
        // The same seed without NLL epochs: its kept weights are the RMSE phase's best.
        let mut rmse_only = config.clone();
        rmse_only.train.nll_epochs = 0;
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        train(
            a.path(),
            &rmse_only,
            &d,
            &TrainOptions::default(),
            &mut Silent,
        )
        .unwrap();
        train(b.path(), &config, &d, &TrainOptions::default(), &mut Silent).unwrap();
        let mut engine = Engine::new(&config.model, 8, 4);
        let norm = read_normalization(b.path(), &config.model).unwrap();
        let nll_of = |engine: &mut Engine, dir: &Path| {
            let w = read_weights(&dir.join(files::WEIGHTS), &engine.model).unwrap();
            engine.mean_loss(&w, &norm, &d.arrays, &d.val, LossKind::Nll)
        };
        let kept = nll_of(&mut engine, b.path());
        assert!(kept <= nll_of(&mut engine, a.path()) + 1e-9);
        let text = fs::read_to_string(b.path().join(files::METRICS)).unwrap();
        for line in text.lines() {
            let m: EpochMetrics = serde_json::from_str(line).unwrap();
            if m.phase == LossKind::Nll {
                assert!(kept <= m.val_loss + 1e-9, "{kept} > {m:?}");
            }
        }
        // calibration.json is written and applied by the predictor; on the split it was
        // fitted on it never raises the NLL at any reported horizon.
        let mut predictor = crate::predictor::Predictor::load(b.path(), 8).unwrap();
        let cal = predictor.calibration().cloned().unwrap();
        assert_eq!(cal.variance_scale.len(), config.model.future_len);
        let calibrated = predictor.evaluate(&d.arrays, &d.val).unwrap();
        let mut raw = predictor.with_calibration(None);
        let uncalibrated = raw.evaluate(&d.arrays, &d.val).unwrap();
        for (c, u) in calibrated
            .nll
            .unwrap()
            .iter()
            .zip(uncalibrated.nll.unwrap())
        {
            assert!(*c <= u + 1e-9, "{c} > {u}");
        }
    }
}
