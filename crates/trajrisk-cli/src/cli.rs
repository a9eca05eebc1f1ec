//! Command-line types (clap), kept apart from the command logic in [`crate::commands`], and
//! their conversion into the libraries' types, in one place.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use trajrisk_data::Split;
use trajrisk_data::baseline::Baseline;
use trajrisk_data::events::EventKind;
use trajrisk_data::prepare::Format;

/// Trajectory prediction and predictive collision risk for highway driving.
#[derive(Debug, Parser)]
#[command(name = "trajrisk", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Read highD or NGSIM recordings and write the sample cache.
    Prepare(PrepareArgs),
    /// Score constant-velocity or constant-acceleration predictions on a sample cache.
    Baseline(BaselineArgs),
    /// Assess the collision risk of every ego candidate in a scene file.
    Risk(RiskArgs),
    /// The whole system on the embedded sample (no downloads): prepare, train, evaluate, assess.
    Demo(DemoArgs),
    /// Train the CSP-GAN-LSTM predictor on a sample cache.
    Train(TrainArgs),
    /// Score a trained run on a split of a sample cache.
    Eval(EvalArgs),
    /// Fit a run's per-step law again (calibration.json: a Student t or a scaled Gaussian) on a cache's validation split.
    Calibrate(CalibrateArgs),
    /// Measure training throughput and inference latency on synthetic batches.
    Bench(BenchArgs),
    /// Find car-following or cut-in scenes in recordings.
    Scenes(ScenesArgs),
    /// Train and score the paper's ablation or feature-study variants; plot a learning curve.
    Experiment(ExperimentArgs),
    /// Predict every vehicle around an ego at one frame of a recording and assess the risk.
    Assess(AssessArgs),
    /// Check the decisions against what really happened: every ego every few seconds assessed,
    /// then its recommendation replayed against the other vehicles' recorded futures.
    Replay(ReplayArgs),
    /// Screen whole recordings: gap, headways, box TTC and predictive risk for every vehicle
    /// every few seconds, written as a Parquet table.
    Screen(ScreenArgs),
}

/// Dataset format of the input files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DatasetFormat {
    /// highD: `NN_recordingMeta.csv`, `NN_tracksMeta.csv`, `NN_tracks.csv` (25 Hz, metres).
    Highd,
    /// NGSIM US-101 / I-80 trajectories (10 Hz, feet), raw 18-column or CSV export.
    Ngsim,
    /// CommonRoad XML scenarios (2017a/2018a or 2020a+ layouts), one recording per file.
    Commonroad,
}

#[derive(Debug, Args)]
pub struct PrepareArgs {
    /// Dataset format of the inputs.
    #[arg(long, value_enum)]
    pub format: DatasetFormat,
    /// Recording files or directories (every recording in a directory is read).
    #[arg(long, required = true, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// Output directory of the sample cache (must not exist or be a previous cache).
    #[arg(long)]
    pub out: PathBuf,
    /// TOML file overriding the data configuration (see `configs/`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Physical baseline predictor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BaselineModel {
    /// Constant velocity from the state at t0.
    Cv,
    /// Constant acceleration from the state at t0.
    Ca,
}

/// Which split of the sample cache to score.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SplitArg {
    Train,
    Val,
    Test,
    All,
}

#[derive(Debug, Args)]
pub struct BaselineArgs {
    /// Sample cache directory written by `trajrisk prepare`.
    #[arg(long)]
    pub data: PathBuf,
    /// Baseline model.
    #[arg(long, value_enum)]
    pub model: BaselineModel,
    /// Split to score.
    #[arg(long, value_enum, default_value = "all")]
    pub split: SplitArg,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RiskArgs {
    /// Scene file (JSON; schema in docs/risk.md).
    #[arg(long)]
    pub scene: PathBuf,
    /// TOML file overriding the risk configuration.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Directory for the risk-map figures (PNG, SVG) and the JSON result.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output directory of the demo.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Sample cache directory written by `trajrisk prepare`.
    #[arg(long)]
    pub data: PathBuf,
    /// Run directory (weights, checkpoint, metrics, resolved config).
    #[arg(long)]
    pub out: PathBuf,
    /// TOML file with `[model]` and `[train]` tables (see `configs/model.toml`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue from the run directory's last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Start from the weights and normalisation of this finished run (fine-tuning); its
    /// `[model]` configuration and time protocol must equal this run's.
    #[arg(long, value_name = "RUN_DIR")]
    pub init: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `calibrate --law`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LawArg {
    /// A variance scale per step.
    Gaussian,
    /// A bivariate Student t: a scale and degrees of freedom per step, matching the
    /// validation coverage of its 0.393 and 0.865 ellipses.
    StudentT,
    /// The same t fitted by maximum likelihood.
    StudentTMaxLikelihood,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Run directory written by `trajrisk train` (its calibration.json is replaced).
    #[arg(long)]
    pub run: PathBuf,
    /// Sample cache directory (its validation split is fitted on).
    #[arg(long)]
    pub data: PathBuf,
    /// The law to fit: `student-t` (a scale and degrees of freedom per step, matched to the
    /// validation coverage), `student-t-max-likelihood`, or `gaussian` (a variance scale per
    /// step, the paper's law) (default: the run's `[train] calibration_law`).
    #[arg(long, value_enum)]
    pub law: Option<LawArg>,
    /// Lower bound of the Gaussian's scales (default: the run's `[train]
    /// calibration_min_variance_scale`).
    #[arg(long)]
    pub min_variance_scale: Option<f64>,
    /// Take the scale nearest 1 within this many standard errors of the maximum-likelihood
    /// scale (default: the run's `[train] calibration_confidence_z`; 0: the ML scale).
    #[arg(long)]
    pub confidence_z: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Run directory written by `trajrisk train`.
    #[arg(long)]
    pub run: PathBuf,
    /// Sample cache directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Split to score.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Timed steps per figure (the median is reported; at least 10).
    #[arg(long, default_value_t = 15)]
    pub steps: usize,
    /// The network with the manoeuvre head (six modes decoded at inference).
    #[arg(long)]
    pub manoeuvres: bool,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Kind of scene to look for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SceneKindArg {
    /// The ego keeps its lane behind the same leader at a similar speed for the whole window.
    CarFollowing,
    /// A vehicle from an adjacent lane becomes the ego's leader with a small gap.
    CutIn,
}

#[derive(Debug, Args)]
pub struct ScenesArgs {
    /// Dataset format of the inputs.
    #[arg(long, value_enum)]
    pub format: DatasetFormat,
    /// Recording files or directories.
    #[arg(long, required = true, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// Kind of scene.
    #[arg(long, value_enum)]
    pub kind: SceneKindArg,
    /// Most scenes to list per recording (best first).
    #[arg(long, default_value_t = 10)]
    pub max: usize,
    /// TOML file overriding the data configuration (window lengths, smoothing).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print `{"scenes": [...]}` on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct AssessArgs {
    /// Dataset format of the input.
    #[arg(long, value_enum)]
    pub format: DatasetFormat,
    /// The recording (a file of it, or a directory holding it).
    #[arg(long, required = true, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// Recording id, when the input holds several recordings.
    #[arg(long)]
    pub recording: Option<i64>,
    /// Vehicle id of the ego.
    #[arg(long)]
    pub ego: i64,
    /// Native frame of t0.
    #[arg(long)]
    pub frame: i64,
    /// Trained run directory (default: the model shipped under `models/`, embedded in the
    /// binary).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Directory for the figure (PNG, SVG) and the JSON result.
    #[arg(long, default_value = "out/assess")]
    pub out: PathBuf,
    /// TOML file with `[data]` and `[risk]` tables.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Sampled trajectories per vehicle for the uncertainty-aware mode (0: mean mode only).
    #[arg(long, default_value_t = 100)]
    pub samples: usize,
    /// Seed of the trajectory sampling.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Print the result as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ScreenArgs {
    /// Dataset format of the inputs.
    #[arg(long, value_enum)]
    pub format: DatasetFormat,
    /// Recording files or directories (every recording in a directory is read).
    #[arg(long, required = true, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// The Parquet file to write (replaced atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Seconds between two screened instants on the recording's frame grid (0: every frame).
    #[arg(long, default_value_t = 1.0)]
    pub every_s: f64,
    /// Only the surrogate measures: no prediction, no risk assessment.
    #[arg(long)]
    pub no_predict: bool,
    /// Trained run directory (default: the shipped model for the input's kind of traffic).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// TOML file with `[data]` and `[risk]` tables.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the critical instants as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// A row is critical with a TTC (ttc_s or ttc_1d_s) below this, s.
    #[arg(long, default_value_t = 1.5)]
    pub ttc_below_s: f64,
    /// A row is critical with a time headway below this, s.
    #[arg(long, default_value_t = 0.5)]
    pub thw_below_s: f64,
    /// A row is critical with a probability of contact above this.
    #[arg(long, default_value_t = 0.1)]
    pub p_contact_above: f64,
    /// How many of the worst vehicles to list.
    #[arg(long, default_value_t = 20)]
    pub worst: usize,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Dataset format of the inputs.
    #[arg(long, value_enum)]
    pub format: DatasetFormat,
    /// Recording files or directories (every recording in a directory is read).
    #[arg(long, required = true, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// Trained run directory (default: the shipped model for the input's kind of traffic).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Seconds between two assessed instants of one ego.
    #[arg(long, default_value_t = 3.0)]
    pub every_s: f64,
    /// Sampled trajectories per vehicle (0: the modes' paths only).
    #[arg(long, default_value_t = 100)]
    pub samples: usize,
    /// Seed of the trajectory sampling.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// TOML file with `[data]` and `[risk]` tables.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Directory for `replay.json`, the reliability table and diagram (PNG, SVG).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary and per-scene rows as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// List every candidate in each scene's row (its P(contact), criteria and what it met in
    /// the recorded futures), to study a decision rule without assessing again.
    #[arg(long)]
    pub candidates: bool,
}

/// Which experiment to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExperimentKind {
    /// Channels 1, 1+2, 1+3, 1+2+3 (Table II).
    Ablation,
    /// The six input feature sets (Table III, Fig. 6).
    Features,
    /// Only the learning-curve plot of the run directory given as `--out`.
    Curve,
}

#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Experiment.
    #[arg(value_enum)]
    pub kind: ExperimentKind,
    /// Sample cache to train on (its train and val splits); needed by `ablation` and `features`.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Sample cache to score on (default: `--data`), e.g. a recording never trained on.
    #[arg(long)]
    pub eval_data: Option<PathBuf>,
    /// Split of the scored cache.
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitArg,
    /// Output directory (one run directory per variant and seed, the tables, the plots); for
    /// `curve`, the run directory.
    #[arg(long)]
    pub out: PathBuf,
    /// TOML file with the `[model]` and `[train]` tables every variant starts from.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seeds per variant (`train.seed`, `train.seed + 1`, ...).
    #[arg(long, default_value_t = 1)]
    pub seeds: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No per-epoch lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

impl DatasetFormat {
    /// The data crate's format.
    pub fn format(self) -> Format {
        match self {
            Self::Highd => Format::Highd,
            Self::Ngsim => Format::Ngsim,
            Self::Commonroad => Format::Commonroad,
        }
    }
}

impl SplitArg {
    /// The cache split (`None` = all).
    pub fn split(self) -> Option<Split> {
        match self {
            Self::Train => Some(Split::Train),
            Self::Val => Some(Split::Val),
            Self::Test => Some(Split::Test),
            Self::All => None,
        }
    }
}

impl BaselineModel {
    /// The data crate's baseline and its name in reports.
    pub fn baseline(self) -> (Baseline, &'static str) {
        match self {
            Self::Cv => (Baseline::Cv, "cv"),
            Self::Ca => (Baseline::Ca, "ca"),
        }
    }
}

impl SceneKindArg {
    /// The data crate's scene kind.
    pub fn kind(self) -> EventKind {
        match self {
            Self::CarFollowing => EventKind::CarFollowing,
            Self::CutIn => EventKind::CutIn,
        }
    }
}
