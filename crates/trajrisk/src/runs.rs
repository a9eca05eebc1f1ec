//! Caches and runs as every command meets them: the thread pool, opening a sample cache and
//! its model view, loading a run's configuration and predictor, the one training call (used
//! by `train`, `experiment` and `demo`) and the one scoring call (`eval`, `experiment`,
//! `demo`), and which model a command uses (a run directory or the embedded shipped one).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajrisk_core::HorizonMetrics;
use trajrisk_data::Split;
use trajrisk_data::cache::SampleCache;
use trajrisk_model::config::RunConfig;
use trajrisk_model::inputs::SampleArrays;
use trajrisk_model::predictor::Predictor;
use trajrisk_model::shipped::{self, ShippedModel};
use trajrisk_model::train::{self, Progress, TrainData, TrainOptions, TrainSummary};

use crate::progress::TrainBar;

/// Batch size of the predictor that scores a cache.
const EVAL_BATCH: usize = 256;

/// Runs `f` on a rayon pool of `threads` threads (all cores when `None`).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        builder = builder.num_threads(n);
    }
    Ok(builder
        .build()
        .context("starting the thread pool")?
        .install(f))
}

/// Opens the sample cache in `dir`; the error names the directory.
pub fn open_cache(dir: &Path) -> Result<SampleCache> {
    SampleCache::open(dir).with_context(|| format!("opening sample cache {}", dir.display()))
}

/// The model's view of a sample cache (borrowed, memory-mapped, described by its manifest).
pub fn sample_arrays(cache: &SampleCache) -> Result<SampleArrays<'_>> {
    if cache.is_empty() {
        bail!("sample cache {} is empty", cache.dir().display());
    }
    SampleArrays::from_cache(cache)
        .with_context(|| format!("reading sample cache {}", cache.dir().display()))
}

/// The training and validation splits of a cache, ready for [`train()`].
pub fn train_data(cache: &SampleCache) -> Result<TrainData<'_>> {
    Ok(TrainData {
        arrays: sample_arrays(cache)?,
        train: cache.indices(Some(Split::Train))?,
        val: cache.indices(Some(Split::Val))?,
        inputs: Some(cache.manifest().config.clone()),
    })
}

/// The one training call: trains `config` on `data` into the run directory `out` (continuing
/// from its checkpoint when `resume`), on `threads` threads, reporting to `progress`.
pub fn train(
    out: &Path,
    config: &RunConfig,
    data: &TrainData<'_>,
    resume: bool,
    threads: Option<usize>,
    progress: &mut (dyn Progress + Send),
) -> Result<TrainSummary> {
    train_from(out, config, data, resume, None, threads, progress)
}

/// [`train()`], starting a fresh run from the weights of the finished run `init` when given.
pub fn train_from(
    out: &Path,
    config: &RunConfig,
    data: &TrainData<'_>,
    resume: bool,
    init: Option<&Path>,
    threads: Option<usize>,
    progress: &mut (dyn Progress + Send),
) -> Result<TrainSummary> {
    let options = TrainOptions {
        resume,
        init: init.map(Path::to_owned),
        ..TrainOptions::default()
    };
    with_threads(threads, || {
        train::train(out, config, data, &options, progress)
    })?
    .with_context(|| format!("training into {}", out.display()))
}

/// Trains `config` on the train and val splits of `cache` into the run directory `out`
/// (from the weights of the run `init` when given), with a progress bar unless `quiet`.
pub fn train_on_cache(
    cache: &SampleCache,
    out: &Path,
    config: &RunConfig,
    resume: bool,
    init: Option<&Path>,
    threads: Option<usize>,
    quiet: bool,
) -> Result<TrainSummary> {
    let data = train_data(cache)?;
    let mut bar = TrainBar::new(quiet);
    let summary = train_from(out, config, &data, resume, init, threads, &mut bar);
    bar.finish();
    summary
}

/// Loads the predictor of a run directory, checking first that it has weights so that the
/// error says what is missing.
pub fn load_predictor(run: &Path, max_batch: usize) -> Result<Predictor> {
    if !run.is_dir() {
        bail!("run directory {} does not exist", run.display());
    }
    if !run.join(train::files::WEIGHTS).is_file() {
        bail!(
            "run directory {} has no {} (is training finished? `trajrisk train --out {}`)",
            run.display(),
            train::files::WEIGHTS,
            run.display()
        );
    }
    Predictor::load(run, max_batch)
        .with_context(|| format!("loading the model in {}", run.display()))
}

/// A trained model a command uses: a run directory, or a model embedded in the binary.
#[derive(Debug, Clone)]
pub enum ModelSource {
    /// A run directory of `trajrisk train`.
    Run(PathBuf),
    /// A model shipped under `models/` and embedded in the binary.
    Shipped(&'static ShippedModel),
}

/// The shipped model fine-tuned on real NGSIM US-101 traffic.
pub const REAL_TRAFFIC_MODEL: &str = "csp-gan-lstm-real-us101";

impl ModelSource {
    /// `--run DIR` when given, else the default shipped model (embedded, so it is found
    /// wherever the binary runs).
    pub fn from_arg(run: Option<&Path>) -> Self {
        match run {
            Some(dir) => Self::Run(dir.to_owned()),
            None => Self::Shipped(shipped::default_model()),
        }
    }

    /// `--run DIR` when given, else the shipped model trained on the input's kind of traffic:
    /// real traffic (`real`: CommonRoad scenarios and NGSIM trajectories) gets
    /// `models/csp-gan-lstm-real-us101`, simulated highD-like traffic the default model.
    pub fn for_input(run: Option<&Path>, real: bool) -> Self {
        match (
            run,
            real.then(|| shipped::find(REAL_TRAFFIC_MODEL)).flatten(),
        ) {
            (None, Some(m)) => Self::Shipped(m),
            _ => Self::from_arg(run),
        }
    }

    /// How reports name it: the run directory, or `models/NAME` for a shipped model.
    pub fn label(&self) -> String {
        match self {
            Self::Run(dir) => dir.display().to_string(),
            Self::Shipped(m) => m.label(),
        }
    }

    /// Its predictor, batches of up to `max_batch` targets per call.
    pub fn predictor(&self, max_batch: usize) -> Result<Predictor> {
        match self {
            Self::Run(dir) => load_predictor(dir, max_batch),
            Self::Shipped(m) => m
                .predictor(max_batch)
                .with_context(|| format!("loading the shipped model {}", m.label())),
        }
    }
}

/// Scores `model` on the samples `indices` of `arrays`.
pub fn evaluate(
    model: &ModelSource,
    arrays: &SampleArrays<'_>,
    indices: &[usize],
    threads: Option<usize>,
) -> Result<HorizonMetrics> {
    with_threads(threads, || -> Result<_> {
        let mut predictor = model.predictor(EVAL_BATCH)?;
        predictor
            .evaluate(arrays, indices)
            .with_context(|| format!("scoring the model in {}", model.label()))
    })?
}

/// Scores `model` on `split` of `cache` (all samples for `None`).
pub fn evaluate_run(
    model: &ModelSource,
    cache: &SampleCache,
    split: Option<Split>,
    threads: Option<usize>,
) -> Result<HorizonMetrics> {
    let arrays = sample_arrays(cache)?;
    let indices = cache.indices(split)?;
    evaluate(model, &arrays, &indices, threads)
}
