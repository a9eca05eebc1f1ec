//! Progress on stderr, in one style: a bar per data stage or training epoch (hidden when
//! stderr is not a terminal, or when quiet), and one line per finished epoch.

use indicatif::{ProgressBar, ProgressStyle};
use trajrisk_model::model::LossKind;
use trajrisk_model::train::{EpochMetrics, Progress};

/// A bar in the one style of the CLI: what runs (prefix), how far, details (message), time.
fn bar(quiet: bool) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(0)
    };
    let style = ProgressStyle::with_template(
        "{spinner} {prefix:<16} [{bar:30}] {pos}/{len} {msg} {elapsed}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    bar
}

/// A bar that follows the stages of a `trajrisk_data` job.
#[derive(Debug)]
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    /// A new bar, or a hidden one when `quiet`.
    pub fn new(quiet: bool) -> Self {
        Self { bar: bar(quiet) }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl trajrisk_data::prepare::Progress for Bar {
    fn stage(&self, name: &str, total: u64) {
        self.bar.set_prefix(name.to_owned());
        self.bar.set_position(0);
        self.bar.set_length(total);
    }

    fn advance(&self, n: u64) {
        self.bar.inc(n);
    }
}

/// A bar per training epoch, and the epoch's line when it ends.
#[derive(Debug)]
pub struct TrainBar {
    bar: ProgressBar,
}

impl TrainBar {
    /// A new bar, or a hidden one (and no epoch lines) when `quiet`.
    pub fn new(quiet: bool) -> Self {
        Self { bar: bar(quiet) }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Progress for TrainBar {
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

/// One line per finished epoch on stderr, prefixed with the run's name (no bar: several runs
/// follow each other).
#[derive(Debug)]
pub struct EpochLog {
    /// Prefix of each line.
    pub name: String,
    /// Print nothing.
    pub quiet: bool,
}

impl Progress for EpochLog {
    fn epoch_end(&mut self, m: &EpochMetrics) {
        if self.quiet {
            return;
        }
        eprintln!("{}: {}", self.name, epoch_line(m));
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
