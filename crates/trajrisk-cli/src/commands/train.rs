//! `trajrisk train`: train the CSP-GAN-LSTM on a sample cache into a run directory.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use trajrisk_data::Split;
use trajrisk_data::cache::SampleCache;
use trajrisk_model::config::{ModelConfig, RunConfig, SV_SLOTS, TrainConfig};
use trajrisk_model::inputs::SampleArrays;
use trajrisk_model::model::LossKind;
use trajrisk_model::train::{self, EpochMetrics, Progress, TrainData, TrainOptions};

use crate::cli::TrainArgs;

/// The model's view of a sample cache (borrowed, memory-mapped).
pub fn sample_arrays(cache: &SampleCache) -> Result<SampleArrays<'_>> {
    let n = cache.len();
    if n == 0 {
        bail!("sample cache {} is empty", cache.dir().display());
    }
    let sv_hist_valid = cache.sv_hist_valid()?;
    let fut = cache.fut()?;
    let arrays = SampleArrays {
        n,
        history_steps: sv_hist_valid.len() / (n * SV_SLOTS),
        future_steps: fut.len() / (n * 2),
        ov_hist: cache.ov_hist()?,
        sv_hist: cache.sv_hist()?,
        sv_mask: cache.sv_mask()?,
        sv_hist_valid,
        fut: Some(fut),
    };
    arrays.validate()?;
    Ok(arrays)
}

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

struct Bar {
    bar: ProgressBar,
}

impl Progress for Bar {
    fn epoch_start(&mut self, epoch: usize, phase: LossKind, batches: usize) {
        self.bar.reset();
        self.bar.set_length(batches as u64);
        self.bar.set_prefix(format!("epoch {epoch:>2} {phase:?}"));
    }

    fn batch(&mut self, done: usize, samples_per_s: f64, loss: f64) {
        self.bar.set_position(done as u64);
        self.bar
            .set_message(format!("{samples_per_s:>6.0} samples/s  loss {loss:.4}"));
    }

    fn epoch_end(&mut self, m: &EpochMetrics) {
        self.bar.println(epoch_line(m));
    }
}

/// One line per finished epoch: losses, validation RMSE per horizon, throughput.
pub fn epoch_line(m: &EpochMetrics) -> String {
    let rmse: Vec<String> = m.val_rmse_m.iter().map(|r| format!("{r:.2}")).collect();
    format!(
        "epoch {:>2} {:?}: train {:.4}  val {:.4}{}  val RMSE [{}] m  {:.0} samples/s",
        m.epoch,
        m.phase,
        m.train_loss,
        m.val_loss,
        if m.improved { " (best)" } else { "" },
        rmse.join(", "),
        m.samples_per_s
    )
}

pub fn run(args: &TrainArgs) -> Result<()> {
    let config = RunConfig {
        model: crate::config::load_table::<ModelConfig>(args.config.as_deref(), "model")?,
        train: crate::config::load_table::<TrainConfig>(args.config.as_deref(), "train")?,
    };
    let summary = train_on_cache(
        &args.data,
        &args.out,
        &config,
        args.resume,
        args.threads,
        args.quiet,
    )?;
    super::experiment::write_learning_curve(&args.out)?;
    eprintln!(
        "trained {} epochs; best validation loss {:.4}; weights in {}",
        summary.epochs,
        summary.best_val,
        args.out.join(train::files::WEIGHTS).display()
    );
    Ok(())
}

/// Trains `config` on the train and val splits of the cache in `data` into the run directory
/// `out`, with a progress bar unless `quiet`.
pub fn train_on_cache(
    data: &std::path::Path,
    out: &std::path::Path,
    config: &RunConfig,
    resume: bool,
    threads: Option<usize>,
    quiet: bool,
) -> Result<train::TrainSummary> {
    let cache = SampleCache::open(data)
        .with_context(|| format!("opening sample cache {}", data.display()))?;
    let arrays = sample_arrays(&cache)?;
    let data = TrainData {
        arrays,
        train: cache.indices(Some(Split::Train))?,
        val: cache.indices(Some(Split::Val))?,
    };
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(0)
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let mut progress = Bar { bar };
    let options = TrainOptions {
        resume,
        abort_after_steps: None,
    };
    let summary = with_threads(threads, || {
        train::train(out, config, &data, &options, &mut progress)
    })?
    .with_context(|| format!("training into {}", out.display()))?;
    progress.bar.finish_and_clear();
    Ok(summary)
}
