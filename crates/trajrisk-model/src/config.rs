//! Model and training configuration (TOML, `deny_unknown_fields`); `Default` holds the paper's
//! values and, where the paper is silent, CS-LSTM's sizes.

use serde::{Deserialize, Serialize};
use trajrisk_core::TimeProtocol;

use crate::calibration::CalibrationLaw;
use crate::optim::AdamConfig;

/// Number of SV slots in the cache, in its slot order (defined by the data crate).
pub use trajrisk_data::neighbours::N_SLOTS as SV_SLOTS;
/// The cache's slot names, in order (e = own lane, l = left, r = right; f ahead, ff second
/// ahead, a alongside, b behind; defined by the data crate).
pub use trajrisk_data::neighbours::SLOTS as SLOT_NAMES;
/// Raw OV features per step in the cache: x, y, vx, vy, ax, ay.
pub const OV_RAW_FEATURES: usize = trajrisk_data::samples::OV_FEATURES.len();
/// Raw SV features per step: the six absolute ones, then SV minus OV for each.
pub const SV_RAW_FEATURES: usize = trajrisk_data::samples::SV_FEATURES.len();

/// Which context channels feed the decoder (Table II).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Channels {
    /// OV dynamics only.
    #[serde(rename = "1")]
    One,
    /// Plus convolutional social pooling.
    #[serde(rename = "1+2")]
    OneTwo,
    /// Plus graph attention.
    #[serde(rename = "1+3")]
    OneThree,
    /// All three (the paper's model).
    #[serde(rename = "1+2+3")]
    All,
}

impl Channels {
    /// Channel 2 (social convolution) is on.
    pub fn social(self) -> bool {
        matches!(self, Self::OneTwo | Self::All)
    }

    /// Channel 3 (graph attention) is on.
    pub fn attention(self) -> bool {
        matches!(self, Self::OneThree | Self::All)
    }

    /// The SV encoder is needed.
    pub fn uses_svs(self) -> bool {
        self.social() || self.attention()
    }
}

/// The input feature sets of Table III.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureSet {
    /// Positions only.
    Pos,
    /// Positions, SVs also relative to the OV.
    PosRel,
    /// Positions and velocities.
    PosVel,
    /// Positions and velocities, SVs also relative.
    PosVelRel,
    /// Positions, velocities and accelerations.
    PosVelAcc,
    /// Everything (the paper's model).
    PosVelAccRel,
}

impl FeatureSet {
    /// All six, in Table III's order.
    pub const ALL: [FeatureSet; 6] = [
        Self::Pos,
        Self::PosRel,
        Self::PosVel,
        Self::PosVelRel,
        Self::PosVelAcc,
        Self::PosVelAccRel,
    ];

    /// Columns of the cache's OV features used.
    pub fn ov_columns(self) -> &'static [usize] {
        match self {
            Self::Pos | Self::PosRel => &[0, 1],
            Self::PosVel | Self::PosVelRel => &[0, 1, 2, 3],
            Self::PosVelAcc | Self::PosVelAccRel => &[0, 1, 2, 3, 4, 5],
        }
    }

    /// Columns of the cache's SV features used.
    pub fn sv_columns(self) -> &'static [usize] {
        match self {
            Self::Pos => &[0, 1],
            Self::PosRel => &[0, 1, 6, 7],
            Self::PosVel => &[0, 1, 2, 3],
            Self::PosVelRel => &[0, 1, 2, 3, 6, 7, 8, 9],
            Self::PosVelAcc => &[0, 1, 2, 3, 4, 5],
            Self::PosVelAccRel => &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
        }
    }
}

/// What the head's means are relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetMode {
    /// Positions in the OV frame (the paper).
    Position,
    /// The residual from a constant-velocity extrapolation of the OV's state at t0.
    CvResidual,
}

/// Sizes and options of the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Context channels.
    pub channels: Channels,
    /// Input features.
    pub features: FeatureSet,
    /// FC embedding of each step's features (CS-LSTM: 32).
    pub embedding_size: usize,
    /// Encoder LSTM hidden size (64).
    pub encoder_size: usize,
    /// Decoder LSTM hidden size (128).
    pub decoder_size: usize,
    /// Channel-1 output size (CS-LSTM's dynamics embedding: 32).
    pub dyn_embedding_size: usize,
    /// Output channels of the 2x2 convolution (CS-LSTM: 64).
    pub conv1_depth: usize,
    /// Output channels of the 1x2 convolution (CS-LSTM: 16).
    pub conv2_depth: usize,
    /// Graph-attention projection size (channel-3 output size).
    pub attention_size: usize,
    /// History points, t0 included (16: 3 s at 0.2 s); part of the time protocol
    /// ([`Self::protocol`]), which must be the training cache's. Older run files call it
    /// `history_steps`.
    #[serde(alias = "history_steps")]
    pub history_len: usize,
    /// Future points (25: 5 s at 0.2 s); part of the time protocol. Older run files call it
    /// `future_steps`.
    #[serde(alias = "future_steps")]
    pub future_len: usize,
    /// Time between points, s; part of the time protocol.
    pub step_s: f64,
    /// What the means are relative to.
    pub target: TargetMode,
    /// Floor added to every predicted sigma, m (0: none, the paper's head). Without one the
    /// NLL of a nearly deterministic target (simulated traffic over the first steps, positions
    /// quantised to 1 cm) is unbounded below and NLL training shrinks sigma towards the
    /// quantisation on the training windows, far below the errors on unseen ones.
    pub min_sigma_m: f64,
    /// How the target is scaled per future step before the head predicts it.
    pub target_scale: TargetScale,
    /// The manoeuvre head: `none` (the paper's unimodal network) or six modes, lateral
    /// (keep, left, right) times longitudinal (normal, braking), each with its probability
    /// and its own decoded law (CS-LSTM(M)). Written to a run's `config.toml` only when not
    /// `none`, so a unimodal run stays readable by binaries that predate the head, and a run
    /// with modes is refused by them, naming the field.
    #[serde(default, skip_serializing_if = "Manoeuvres::is_none")]
    pub manoeuvres: Manoeuvres,
}

/// Which manoeuvre modes the network predicts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Manoeuvres {
    /// One law per step (the paper).
    #[default]
    None,
    /// Six modes: lateral keep/left/right times longitudinal normal/braking, labelled from
    /// the data as [`trajrisk_data::manoeuvre`] says.
    LateralLongitudinal,
}

impl Manoeuvres {
    /// True for the unimodal network.
    pub fn is_none(&self) -> bool {
        *self == Self::None
    }

    /// Modes the network predicts (1 without the head).
    pub fn modes(self) -> usize {
        match self {
            Self::None => 1,
            Self::LateralLongitudinal => {
                trajrisk_data::manoeuvre::LATERAL.len()
                    * trajrisk_data::manoeuvre::LONGITUDINAL.len()
            }
        }
    }
}

/// How targets are scaled (the head predicts `target / scale_m[k]`, and sigma in those units).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetScale {
    /// Root mean square of the target at each step (fitted on the training split).
    PerStep,
    /// One scale for all steps: the largest per-step root mean square (usually the last step's).
    Global,
}

/// The default is the shipped models' recipe (the paper's network predicting the residual
/// from a constant-velocity extrapolation, with a 2 cm sigma floor: see
/// `models/csp-gan-lstm-highd-sim/README.md` for why); [`ModelConfig::paper`] is the paper's
/// literal head (`configs/paper.toml`). A run's `config.toml` always states every field but
/// `manoeuvres` (absent: `none`); one written before `min_sigma_m` and `target_scale`
/// existed reads them as the paper's (`run_dir::read_config`).
impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            channels: Channels::All,
            features: FeatureSet::PosVelAccRel,
            embedding_size: 32,
            encoder_size: 64,
            decoder_size: 128,
            dyn_embedding_size: 32,
            conv1_depth: 64,
            conv2_depth: 16,
            attention_size: 32,
            history_len: 16,
            future_len: 25,
            step_s: 0.2,
            target: TargetMode::CvResidual,
            min_sigma_m: 0.02,
            target_scale: TargetScale::PerStep,
            manoeuvres: Manoeuvres::None,
        }
    }
}

impl ModelConfig {
    /// The paper's network read literally: positions predicted directly, no sigma floor.
    pub fn paper() -> Self {
        Self {
            target: TargetMode::Position,
            min_sigma_m: 0.0,
            ..Self::default()
        }
    }
}

/// Largest layer size (hidden units, channels) a configuration may ask for: 16x the paper's
/// largest, so a typo or a corrupt `config.toml` is refused instead of allocating gigabytes.
pub const MAX_LAYER_SIZE: usize = 2048;
/// Longest history or future (steps) a configuration may ask for (10x the paper's).
pub const MAX_SEQUENCE_STEPS: usize = 256;
/// Largest batch a configuration may ask for.
pub const MAX_BATCH_SIZE: usize = 1 << 16;

/// A configuration value outside what the network can use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` = {value}: {problem}")]
pub struct ConfigError {
    /// The field, as in the TOML file (`model.encoder_size`).
    pub field: String,
    /// The value, as written.
    pub value: String,
    /// What is wrong.
    pub problem: String,
}

fn in_range(field: &str, value: usize, max: usize) -> Result<(), ConfigError> {
    if value == 0 || value > max {
        return Err(ConfigError {
            field: field.to_owned(),
            value: value.to_string(),
            problem: format!("must be between 1 and {max}"),
        });
    }
    Ok(())
}

impl ModelConfig {
    /// Checks every size against [`MAX_LAYER_SIZE`] / [`MAX_SEQUENCE_STEPS`] and the step.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, v) in [
            ("model.embedding_size", self.embedding_size),
            ("model.encoder_size", self.encoder_size),
            ("model.decoder_size", self.decoder_size),
            ("model.dyn_embedding_size", self.dyn_embedding_size),
            ("model.conv1_depth", self.conv1_depth),
            ("model.conv2_depth", self.conv2_depth),
            ("model.attention_size", self.attention_size),
        ] {
            in_range(field, v, MAX_LAYER_SIZE)?;
        }
        in_range("model.history_len", self.history_len, MAX_SEQUENCE_STEPS)?;
        in_range("model.future_len", self.future_len, MAX_SEQUENCE_STEPS)?;
        if !(self.step_s.is_finite() && self.step_s > 0.0) {
            return Err(ConfigError {
                field: "model.step_s".to_owned(),
                value: self.step_s.to_string(),
                problem: "must be a positive number of seconds".to_owned(),
            });
        }
        Ok(())
    }
}

impl TrainConfig {
    /// Checks the batch and shard sizes and the optimiser's numbers.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_range("train.batch_size", self.batch_size, MAX_BATCH_SIZE)?;
        in_range("train.shard_size", self.shard_size, MAX_BATCH_SIZE)?;
        let numbers = [
            ("train.grad_clip_norm", f64::from(self.grad_clip_norm)),
            ("train.adam.lr", f64::from(self.adam.lr)),
        ];
        for (field, v) in numbers {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError {
                    field: field.to_owned(),
                    value: v.to_string(),
                    problem: "must be a positive number".to_owned(),
                });
            }
        }
        let non_negative = [
            (
                "train.calibration_min_variance_scale",
                self.calibration_min_variance_scale,
            ),
            (
                "train.calibration_confidence_z",
                self.calibration_confidence_z,
            ),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError {
                    field: field.to_owned(),
                    value: v.to_string(),
                    problem: "must be a finite number >= 0".to_owned(),
                });
            }
        }
        Ok(())
    }
}

impl RunConfig {
    /// Checks both tables.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.model.validate()?;
        self.train.validate()
    }
}

impl ModelConfig {
    /// The time protocol the network is built for: trained on a cache of this protocol, it
    /// refuses data of any other.
    pub fn protocol(&self) -> TimeProtocol {
        TimeProtocol {
            step_s: self.step_s,
            history_len: self.history_len,
            future_len: self.future_len,
        }
    }

    /// Sets the time protocol (the training cache's).
    pub fn set_protocol(&mut self, p: TimeProtocol) {
        self.step_s = p.step_s;
        self.history_len = p.history_len;
        self.future_len = p.future_len;
    }

    /// A tiny configuration for tests (all channels, small sizes, short sequences).
    pub fn tiny() -> Self {
        Self {
            embedding_size: 4,
            encoder_size: 5,
            decoder_size: 6,
            dyn_embedding_size: 3,
            conv1_depth: 4,
            conv2_depth: 3,
            attention_size: 4,
            history_len: 4,
            future_len: 5,
            ..Self::default()
        }
    }
}

/// Optimisation schedule and engine settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Seed of the initialisation and the shuffling.
    pub seed: u64,
    /// Samples per optimiser step (the paper's 256).
    pub batch_size: usize,
    /// Samples per thread task: a batch is cut into shards of this size whose gradients are
    /// summed in a fixed order, so results do not depend on the thread count. 64 measured
    /// about 5 % faster than 128 on one thread (cache locality) and balances better on two.
    pub shard_size: usize,
    /// Epochs with the RMSE loss (pre-training, the paper's 5).
    pub rmse_epochs: usize,
    /// Epochs with the NLL loss (the paper's 10).
    pub nll_epochs: usize,
    /// Stop a phase after this many epochs without a better validation loss.
    pub patience: usize,
    /// Adam's hyper-parameters.
    pub adam: AdamConfig,
    /// Learning rate of the NLL epochs (unset: `adam.lr` for both phases).
    pub nll_lr: Option<f32>,
    /// The law fitted on validation after training: `"student_t"` (a scale and degrees of
    /// freedom per step; heavy-tailed, calibrated coverage) or `"gaussian"` (a variance scale
    /// per step; the paper's law). See [`crate::calibration`].
    pub calibration_law: CalibrationLaw,
    /// Lower bound of the per-step variance scales of the Gaussian calibration
    /// (1: calibration only widens the sigmas; 0: the plain maximum-likelihood scale). See
    /// [`crate::calibration`].
    pub calibration_min_variance_scale: f64,
    /// Standard errors of the maximum-likelihood variance scale within which calibration
    /// takes the scale nearest 1 (2: re-scale a step only as far as the validation windows
    /// show; 0: the maximum-likelihood scale). See [`crate::calibration`].
    pub calibration_confidence_z: f64,
    /// Global gradient-norm bound (CS-LSTM's 10).
    pub grad_clip_norm: f32,
    /// Use every `train_stride`-th training sample (1 = all).
    pub train_stride: usize,
    /// Cap on the training samples per epoch (after the stride); `None` = all.
    pub max_train_samples: Option<usize>,
    /// Cap on the validation samples; `None` = all.
    pub max_val_samples: Option<usize>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            batch_size: 256,
            shard_size: 64,
            rmse_epochs: 6,
            nll_epochs: 10,
            patience: 3,
            adam: AdamConfig::default(),
            nll_lr: None,
            calibration_law: CalibrationLaw::StudentT,
            calibration_min_variance_scale: 1.0,
            calibration_confidence_z: 2.0,
            grad_clip_norm: 10.0,
            train_stride: 1,
            max_train_samples: None,
            max_val_samples: None,
        }
    }
}

/// A run's full configuration, as saved in the run directory.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The network.
    pub model: ModelConfig,
    /// The optimisation.
    pub train: TrainConfig,
    /// The `[data]` of the cache the run was trained on, which says how its inputs were made
    /// (the history estimator above all); prediction from recordings builds inputs the same
    /// way. `None` in runs written before it was recorded: see [`RunConfig::input_smoothing`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<trajrisk_data::DataConfig>,
}

impl RunConfig {
    /// How the run's inputs were smoothed: the recorded `[data.smoothing]`, or for a run that
    /// records none (written before the estimator was recorded, so before `kalman` existed)
    /// the causal `window` estimator that every such run's inputs were made with by default.
    pub fn input_smoothing(&self) -> trajrisk_data::config::SmoothingConfig {
        match &self.data {
            Some(d) => d.smoothing.clone(),
            None => trajrisk_data::config::SmoothingConfig::before_kalman(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run written before its inputs were recorded (no `[data]`, as every run then)
    /// keeps the estimator its inputs had, `window`, whatever the default is now; one that
    /// records them keeps what it records.
    #[test]
    fn a_run_without_recorded_inputs_keeps_the_window_estimator() {
        use trajrisk_data::causal::CausalMethod;
        let old: RunConfig = toml::from_str("[model]\nstep_s = 0.2\n").unwrap();
        assert_eq!(old.data, None);
        assert_eq!(old.input_smoothing().causal, CausalMethod::Window);
        let text = "[data.smoothing]\ncausal = \"poly\"\nfit_s = 3.0\n";
        let recorded: RunConfig = toml::from_str(text).unwrap();
        let s = recorded.input_smoothing();
        assert_eq!((s.causal, s.fit_s), (CausalMethod::Poly, 3.0));
        let back: RunConfig = toml::from_str(&toml::to_string(&recorded).unwrap()).unwrap();
        assert_eq!(back, recorded);
    }

    #[test]
    fn toml_round_trip_and_unknown_fields_rejected() {
        let cfg = RunConfig::default();
        let text = toml::to_string(&cfg).unwrap();
        let back: RunConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, cfg);
        let partial: RunConfig =
            toml::from_str("[model]\nchannels = \"1+3\"\nfeatures = \"pos_vel\"\n").unwrap();
        assert_eq!(partial.model.channels, Channels::OneThree);
        assert_eq!(partial.model.features.sv_columns(), &[0, 1, 2, 3]);
        assert!(toml::from_str::<RunConfig>("[model]\nencoder = 3\n").is_err());
    }

    #[test]
    fn calibration_law_defaults_to_the_t_and_names_the_choices() {
        assert_eq!(
            RunConfig::default().train.calibration_law,
            CalibrationLaw::StudentT
        );
        let paper: RunConfig = toml::from_str("[train]\ncalibration_law = \"gaussian\"\n").unwrap();
        assert_eq!(paper.train.calibration_law, CalibrationLaw::Gaussian);
        let err = toml::from_str::<RunConfig>("[train]\ncalibration_law = \"t\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 2") && err.contains("student_t_max_likelihood"),
            "{err}"
        );
    }
}
