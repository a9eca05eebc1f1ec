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

use std::fs;
use std::path::Path;
use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::artefact::write_recorded;
use crate::calibration::{Calibration, ScaleRule};
use crate::config::{RunConfig, TrainConfig};
use crate::engine::Engine;
use crate::error::ModelError;
use crate::inputs::{Normalization, SampleArrays};
use crate::model::LossKind;
use crate::optim::Adam;
pub use crate::run_dir::{
    Resumed, files, read_checkpoint, read_config, read_init, read_normalization, read_weights,
};
use crate::run_dir::{
    SHUFFLE_STREAM, TrainState, append_metrics, format_err, truncate_metrics, write_checkpoint,
    write_weights,
};
pub(crate) use crate::scoring::gaussian_is_finite;
pub use crate::scoring::{evaluate, fit_calibration};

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
    /// Training and validation windows left out because their manoeuvre could not be
    /// labelled (a track without lanes), with the manoeuvre head; 0 without it.
    pub unlabelled: [usize; 2],
}

fn shuffle(indices: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..indices.len()).rev() {
        let j = rng.random_range(0..=i);
        indices.swap(i, j);
    }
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
    let (train_idx, val_idx, unlabelled) = split_indices(tc, &config.model, data)?;
    fs::create_dir_all(run).map_err(|e| ModelError::io(run, e))?;
    let ckpt_path = run.join(files::CHECKPOINT);
    let weights_path = run.join(files::WEIGHTS);
    let metrics_path = run.join(files::METRICS);

    let mut engine = Engine::new(&config.model, tc.batch_size, tc.shard_size);
    let specs = engine.model.tensor_specs().to_vec();
    let mut t = if options.resume && ckpt_path.exists() {
        Trainer::resume(run, config, data, &metrics_path)?
    } else {
        Trainer::start(
            run,
            config,
            data,
            options,
            &engine,
            &train_idx,
            &metrics_path,
        )?
    };
    let phase_epochs = [tc.rmse_epochs, tc.nll_epochs];
    let mut last_phase_best = t.state.best_val;
    while t.state.phase < 2 {
        if t.state.phase_epochs_done >= phase_epochs[t.state.phase]
            || t.state.epochs_since_best >= tc.patience.max(1)
        {
            // Phase finished (budget spent or early stop): move to the next one.
            if t.state.best_val.is_finite() {
                last_phase_best = t.state.best_val;
            }
            t.next_phase(&weights_path, &mut engine, data, &val_idx)?;
            continue;
        }
        let kind = phase_kind(t.state.phase);
        let (train_loss, samples_per_s) =
            t.train_epoch(&mut engine, data, &train_idx, tc, options, progress)?;
        let val_loss = engine.mean_loss(&t.params, &t.norm, &data.arrays, &val_idx, kind);
        let val = evaluate(
            &mut engine,
            &t.params,
            &t.norm,
            &data.arrays,
            &val_idx,
            None,
        )?;
        let improved = val_loss < t.state.best_val;
        if improved {
            t.state.best_val = val_loss;
            t.state.epochs_since_best = 0;
            write_weights(run, config, &specs, &t.params)?;
        } else {
            t.state.epochs_since_best += 1;
        }
        let epoch = t.state.next_epoch;
        let metrics = EpochMetrics {
            epoch,
            phase: kind,
            train_loss,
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
        t.state.next_epoch = epoch + 1;
        t.state.phase_epochs_done += 1;
        t.state.adam_step = t.adam.step;
        t.state.rng_word_pos = t.rng.get_word_pos().to_string();
        write_checkpoint(run, config, &specs, &t.params, &t.adam, &t.state)?;
    }
    let calibration = calibrate_kept(run, config, &mut engine, &t.norm, data)?;
    Ok(TrainSummary {
        epochs: t.state.next_epoch,
        best_val: last_phase_best,
        calibration,
        unlabelled,
    })
}

/// Training and validation indices, and how many of each were left out unlabelled.
type Splits = (Vec<usize>, Vec<usize>, [usize; 2]);

/// The training and validation indices one invocation uses: every `train_stride`-th training
/// sample, each list capped by its `max_*_samples`; neither may be empty. With the manoeuvre
/// head, windows whose manoeuvre is unknown are left out first, and counted (the third
/// value: training, validation).
fn split_indices(
    tc: &TrainConfig,
    model: &crate::config::ModelConfig,
    data: &TrainData<'_>,
) -> Result<Splits, ModelError> {
    let stride = tc.train_stride.max(1);
    let (train, val, unlabelled) = labelled(model, &data.arrays, &data.train, &data.val)?;
    let mut train_idx: Vec<usize> = train.into_iter().step_by(stride).collect();
    if let Some(cap) = tc.max_train_samples {
        train_idx.truncate(cap);
    }
    let mut val_idx = val;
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
    Ok((train_idx, val_idx, unlabelled))
}

/// `train` and `val` without the windows whose manoeuvre labels are unknown, and how many
/// each lost; unchanged without the manoeuvre head.
pub(crate) fn labelled(
    model: &crate::config::ModelConfig,
    arrays: &SampleArrays<'_>,
    train: &[usize],
    val: &[usize],
) -> Result<Splits, ModelError> {
    if model.manoeuvres.is_none() {
        return Ok((train.to_vec(), val.to_vec(), [0, 0]));
    }
    let labels = arrays.manoeuvre.ok_or(ModelError::NoManoeuvreLabels {
        manoeuvres: "lateral_longitudinal",
        purpose: "train",
    })?;
    let known = |&i: &usize| {
        trajrisk_data::manoeuvre::mode_index(labels[2 * i], labels[2 * i + 1]).is_some()
    };
    let keep = |idx: &[usize]| -> Vec<usize> { idx.iter().copied().filter(known).collect() };
    let (t, v) = (keep(train), keep(val));
    let lost = [train.len() - t.len(), val.len() - v.len()];
    Ok((t, v, lost))
}

/// What training carries from one epoch to the next: the normalisation, the weights, Adam's
/// state, the shuffling RNG and the bookkeeping each checkpoint saves.
struct Trainer {
    norm: Normalization,
    params: Vec<f32>,
    adam: Adam,
    rng: ChaCha8Rng,
    state: TrainState,
    /// Optimiser steps taken by this invocation (for [`TrainOptions::abort_after_steps`]).
    steps_this_call: usize,
}

impl Trainer {
    /// Continues from the run's checkpoint (`--resume`), dropping the metric lines of epochs
    /// after it.
    fn resume(
        run: &Path,
        config: &RunConfig,
        data: &TrainData<'_>,
        metrics_path: &Path,
    ) -> Result<Self, ModelError> {
        let saved = read_config(run)?;
        // A cache of another time protocol is named as such, not as a changed configuration.
        saved
            .model
            .protocol()
            .check_data(&data.arrays.protocol())
            .map_err(crate::inputs::InputError::from)?;
        let r = read_checkpoint(run, config)?;
        truncate_metrics(metrics_path, r.state.next_epoch)?;
        Ok(Self {
            norm: r.norm,
            params: r.params,
            adam: r.adam,
            rng: r.rng,
            state: r.state,
            steps_this_call: 0,
        })
    }

    /// Starts a run: random weights (or those of `options.init`, a fine-tuning run, with the
    /// normalisation they were trained with), the configuration and normalisation written.
    fn start(
        run: &Path,
        config: &RunConfig,
        data: &TrainData<'_>,
        options: &TrainOptions,
        engine: &Engine,
        train_idx: &[usize],
        metrics_path: &Path,
    ) -> Result<Self, ModelError> {
        let tc = &config.train;
        if run.join(files::CHECKPOINT).exists() {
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
                Normalization::fit(&data.arrays, train_idx, &config.model),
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
            fs::remove_file(metrics_path).map_err(|e| ModelError::io(metrics_path, e))?;
        }
        Ok(Self {
            norm,
            params,
            adam: Adam::new(tc.adam, engine.model.num_params()),
            // The shuffling stream is separate from the initialisation stream.
            rng: ChaCha8Rng::seed_from_u64(tc.seed ^ SHUFFLE_STREAM),
            state: TrainState {
                next_epoch: 0,
                adam_step: 0,
                rng_word_pos: "0".to_owned(),
                best_val: f64::INFINITY,
                epochs_since_best: 0,
                phase: 0,
                phase_epochs_done: 0,
            },
            steps_this_call: 0,
        })
    }

    /// Moves to the next phase. The NLL phase has to beat the validation NLL of the weights
    /// kept so far (the RMSE phase's best, whose sigmas are the untrained head's): an NLL
    /// epoch that makes the sigmas worse is never kept.
    fn next_phase(
        &mut self,
        weights_path: &Path,
        engine: &mut Engine,
        data: &TrainData<'_>,
        val_idx: &[usize],
    ) -> Result<(), ModelError> {
        let state = &mut self.state;
        state.phase += 1;
        state.phase_epochs_done = 0;
        state.epochs_since_best = 0;
        state.best_val = if state.phase == 1 && weights_path.exists() {
            let kept = read_weights(weights_path, &engine.model)?;
            engine.mean_loss(&kept, &self.norm, &data.arrays, val_idx, LossKind::Nll)
        } else {
            f64::INFINITY
        };
        Ok(())
    }

    /// One epoch of the current phase's optimiser steps over the shuffled training samples;
    /// returns the mean training loss and the samples per second.
    fn train_epoch(
        &mut self,
        engine: &mut Engine,
        data: &TrainData<'_>,
        train_idx: &[usize],
        tc: &TrainConfig,
        options: &TrainOptions,
        progress: &mut dyn Progress,
    ) -> Result<(f64, f64), ModelError> {
        let kind = phase_kind(self.state.phase);
        self.adam.config.lr = match (kind, tc.nll_lr) {
            (LossKind::Nll, Some(lr)) => lr,
            _ => tc.adam.lr,
        };
        let epoch = self.state.next_epoch;
        let mut order = train_idx.to_vec();
        shuffle(&mut order, &mut self.rng);
        let batches = order.len().div_ceil(tc.batch_size);
        progress.epoch_start(epoch, kind, batches);
        let start = Instant::now();
        let mut loss_sum = 0.0;
        for (b, batch) in order.chunks(tc.batch_size).enumerate() {
            let report = engine.train_step(
                &mut self.params,
                &mut self.adam,
                &self.norm,
                &data.arrays,
                batch,
                kind,
                tc.grad_clip_norm,
            );
            if !report.loss.is_finite() {
                return Err(ModelError::NonFinite { epoch, step: b });
            }
            loss_sum += report.loss * batch.len() as f64;
            self.steps_this_call += 1;
            let done = ((b + 1) * tc.batch_size).min(order.len());
            progress.batch(
                b + 1,
                done as f64 / start.elapsed().as_secs_f64().max(1e-9),
                loss_sum / done as f64,
            );
            if options.abort_after_steps == Some(self.steps_this_call) {
                return Err(ModelError::Aborted {
                    steps: self.steps_this_call,
                });
            }
        }
        let samples_per_s = order.len() as f64 / start.elapsed().as_secs_f64().max(1e-9);
        Ok((loss_sum / order.len() as f64, samples_per_s))
    }
}

/// The law of the kept weights, fitted on the whole validation split (one forward pass;
/// `max_val_samples` only caps the per-epoch validation) and written to `calibration.json`.
fn calibrate_kept(
    run: &Path,
    config: &RunConfig,
    engine: &mut Engine,
    norm: &Normalization,
    data: &TrainData<'_>,
) -> Result<Calibration, ModelError> {
    let tc = &config.train;
    let kept = read_weights(&run.join(files::WEIGHTS), &engine.model)?;
    let calibration = fit_calibration(
        engine,
        &kept,
        norm,
        &data.arrays,
        &data.val,
        ScaleRule {
            law: tc.calibration_law,
            min_variance_scale: tc.calibration_min_variance_scale,
            confidence_z: tc.calibration_confidence_z,
        },
    )?;
    calibration.write(run)?;
    Ok(calibration)
}

#[cfg(test)]
mod tests;
