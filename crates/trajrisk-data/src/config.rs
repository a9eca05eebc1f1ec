//! Configuration of the data pipeline. `Default` holds the paper's protocol.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use trajrisk_core::{Recording, TimeProtocol};

use crate::causal::{CausalMethod, CausalSmoothing, HistorySmoothing};
use crate::error::{DataError, Result};
use crate::filter::Butterworth1;
use crate::kalman::{KalmanModel, NoiseHistory};

/// How samples are assigned to train / val / test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitKind {
    /// Leak-free: each recording cut into contiguous time blocks, blocks shuffled with the seed;
    /// windows crossing a block border are dropped, so no test window shares a frame with a
    /// training window.
    TimeBlocks,
    /// As the CS-LSTM reference: by vehicle id within each recording (the first 70 % of the id
    /// range train, the next 10 % val, the rest test). Windows of different splits overlap in
    /// time; use only to compare with published numbers.
    Legacy,
    /// By whole input files (short scenarios): files that may share vehicles are listed
    /// together in `groups`; named `test_files`/`val_files` leave out every file sharing a
    /// group with them, otherwise connected groups are dealt whole by the fractions.
    FileGroups,
}

/// Split configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SplitConfig {
    /// Split scheme.
    pub kind: SplitKind,
    /// Length of a time block (time-block split), s.
    pub block_s: f64,
    /// Fraction of blocks (or of the vehicle-id range) for training.
    pub train_fraction: f64,
    /// Fraction for validation; the rest is test.
    pub val_fraction: f64,
    /// Seed of the block shuffle.
    pub seed: u64,
    /// File-group split: sets of file names (without `.gz` and `.xml`) that may share vehicles.
    pub groups: Vec<Vec<String>>,
    /// File-group split: the test files (empty: deal the groups by the fractions).
    pub test_files: Vec<String>,
    /// File-group split: the validation files.
    pub val_files: Vec<String>,
    /// File-group split: leave out of training every file sharing a vehicle with a validation
    /// file (the default). `false` keeps them: validation then only steers early stopping on
    /// a slightly optimistic signal, while the test files stay isolated, which a small
    /// dataset whose files are all linked needs to keep any training data.
    pub isolate_val: bool,
}

impl Default for SplitConfig {
    fn default() -> Self {
        Self {
            kind: SplitKind::TimeBlocks,
            block_s: 60.0,
            train_fraction: 0.7,
            val_fraction: 0.1,
            seed: 42,
            groups: Vec::new(),
            test_files: Vec::new(),
            val_files: Vec::new(),
            isolate_val: true,
        }
    }
}

/// Where the smoothing of a dataset is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SmoothingMode {
    /// Every history state from positions at or before t0 only (what a vehicle can do online);
    /// the future ground truth smoothed on its own.
    Causal,
    /// The paper's protocol: each whole track smoothed zero phase before windows are cut, so a
    /// history sees up to a filter length of the future.
    WholeTrack,
}

/// Low-pass smoothing of positions (velocities and accelerations are then derived from the
/// smoothed positions), or in causal mode the history estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothingConfig {
    /// Smooth NGSIM positions (its recorded velocities and accelerations are noisy).
    pub ngsim: bool,
    /// Smooth highD positions (off: highD is already RTS-smoothed).
    pub highd: bool,
    /// Smooth CommonRoad positions (real tracks carry tracking noise; off: the recorded
    /// velocities and accelerations are projected on the road frame).
    pub commonroad: bool,
    /// Cut-off frequency of the first-order Butterworth filter, Hz.
    pub cutoff_hz: f64,
    /// Causal per-window estimates (default) or whole-track smoothing (the paper's protocol).
    pub mode: SmoothingMode,
    /// The causal estimator of the history (mode `causal`).
    pub causal: CausalMethod,
    /// Past seconds before the history window the causal estimator may use, s.
    pub lookback_s: f64,
    /// Length of the quadratic fit of the `poly` estimator, s.
    pub fit_s: f64,
    /// Motion model of the `kalman` estimator (`constant_velocity`, the best measured for
    /// constant-velocity prediction on real traffic; `singer` and `constant_acceleration`
    /// estimate the acceleration too).
    pub kalman_model: KalmanModel,
}

impl Default for SmoothingConfig {
    fn default() -> Self {
        Self {
            ngsim: true,
            highd: false,
            commonroad: true,
            cutoff_hz: 1.0,
            mode: SmoothingMode::Causal,
            causal: CausalMethod::Kalman,
            lookback_s: 0.0,
            fit_s: 1.0,
            kalman_model: KalmanModel::ConstantVelocity,
        }
    }
}

impl SmoothingConfig {
    /// The defaults before the `kalman` estimator was added (causal `window`): what a run
    /// that does not record its inputs' smoothing was trained with unless told otherwise.
    pub fn before_kalman() -> Self {
        Self {
            causal: CausalMethod::Window,
            ..Self::default()
        }
    }
}

/// The data pipeline's configuration (the `[data]` table of a run configuration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// Sampling interval of histories and futures, s.
    pub step_s: f64,
    /// History length before t0, s (16 points including t0 by default).
    pub history_s: f64,
    /// Prediction horizon after t0, s (25 points by default).
    pub future_s: f64,
    /// Distance between consecutive t0 along a track, s.
    pub stride_s: f64,
    /// A denser stride for training windows only, s (unset: `stride_s` for all splits).
    /// Validation and test windows stay on the `stride_s` grid, so evaluation keeps the
    /// paper's protocol while training sees more (overlapping) windows.
    pub train_stride_s: Option<f64>,
    /// Train / val / test split.
    pub split: SplitConfig,
    /// Position smoothing per dataset.
    pub smoothing: SmoothingConfig,
    /// The most bytes one input file may hold once decompressed (plain or gzip), bytes; a
    /// larger one is refused while it is read, naming the file and this limit.
    pub max_input_bytes: u64,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            step_s: 0.2,
            history_s: 3.0,
            future_s: 5.0,
            stride_s: 1.0,
            train_stride_s: None,
            split: SplitConfig::default(),
            smoothing: SmoothingConfig::default(),
            max_input_bytes: crate::io::DEFAULT_MAX_INPUT_BYTES,
        }
    }
}

/// The configuration converted to whole native frames of one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameProtocol {
    /// Native frames per sample step.
    pub step_frames: i64,
    /// History points including t0 (16 in the paper: 3 s of 0.2 s steps, then t0), the same
    /// `history_len` as `TimeProtocol`'s.
    pub history_len: usize,
    /// Future steps after t0.
    pub future_len: usize,
    /// Native frames between consecutive t0 of validation and test windows.
    pub stride_frames: i64,
    /// Native frames between consecutive t0 of training windows.
    pub train_stride_frames: i64,
    /// Native frames per time block of the split (0 for the legacy split).
    pub block_frames: i64,
    /// How history states are estimated ([`HistorySmoothing::AsRead`] unless the recording
    /// was read raw for causal smoothing; see [`DataConfig::causal_history`]).
    pub history: HistorySmoothing,
}

impl FrameProtocol {
    /// Native frames from the first history point to t0.
    pub fn history_frames(&self) -> i64 {
        (self.history_len as i64 - 1) * self.step_frames
    }

    /// Native frames from t0 to the last future point.
    pub fn future_frames(&self) -> i64 {
        self.future_len as i64 * self.step_frames
    }

    /// Native frame of history point `h` (0 = oldest, `history_len - 1` = t0) for t0 `t0_frame`.
    pub fn history_frame(&self, t0_frame: i64, h: usize) -> i64 {
        t0_frame - (self.history_len - 1 - h) as i64 * self.step_frames
    }
}

impl DataConfig {
    /// Number of history points including t0.
    pub fn history_len(&self) -> usize {
        (self.history_s / self.step_s).round() as usize + 1
    }

    /// Number of future points.
    pub fn future_len(&self) -> usize {
        (self.future_s / self.step_s).round() as usize
    }

    /// The time protocol of the samples this configuration makes (a cache's, or a scene's
    /// targets): `step_s`, [`Self::history_len`], [`Self::future_len`].
    pub fn time_protocol(&self) -> TimeProtocol {
        TimeProtocol {
            step_s: self.step_s,
            history_len: self.history_len(),
            future_len: self.future_len(),
        }
    }

    /// Checks the values and converts them to native frames at `frame_rate_hz`.
    pub fn protocol(&self, frame_rate_hz: f64) -> Result<FrameProtocol> {
        self.validate()?;
        let frames = |field: &str, seconds: f64| -> Result<i64> {
            let f = seconds * frame_rate_hz;
            if (f - f.round()).abs() > 1e-6 || f.round() < 1.0 {
                return Err(DataError::Config {
                    field: field.to_owned(),
                    message: format!(
                        "{seconds} s is not a whole number of frames at {frame_rate_hz} Hz"
                    ),
                });
            }
            Ok(f.round() as i64)
        };
        let step_frames = frames("step_s", self.step_s)?;
        let steps = |field: &str, seconds: f64| -> Result<usize> {
            let n = seconds / self.step_s;
            if (n - n.round()).abs() > 1e-6 || n.round() < 1.0 {
                return Err(DataError::Config {
                    field: field.to_owned(),
                    message: format!(
                        "{seconds} s is not a whole number of {} s steps",
                        self.step_s
                    ),
                });
            }
            Ok(n.round() as usize)
        };
        Ok(FrameProtocol {
            step_frames,
            history_len: steps("history_s", self.history_s)? + 1,
            future_len: steps("future_s", self.future_s)?,
            stride_frames: frames("stride_s", self.stride_s)?,
            train_stride_frames: match self.train_stride_s {
                Some(s) => frames("train_stride_s", s)?,
                None => frames("stride_s", self.stride_s)?,
            },
            block_frames: match self.split.kind {
                SplitKind::TimeBlocks => frames("split.block_s", self.split.block_s)?,
                SplitKind::Legacy | SplitKind::FileGroups => 0,
            },
            history: HistorySmoothing::AsRead,
        })
    }

    /// The causal estimator of `recording`, read raw (the history smoothing of
    /// [`FrameProtocol::history`] for datasets smoothed in mode `causal`); for `kalman`, with
    /// the recording's noise levels over time.
    pub fn causal_history(&self, recording: &Recording) -> HistorySmoothing {
        let frame_rate_hz = recording.frame_rate_hz;
        let frames = |s: f64| (s * frame_rate_hz).round().max(0.0) as i64;
        let s = &self.smoothing;
        HistorySmoothing::Causal(CausalSmoothing {
            method: s.causal,
            filter: Butterworth1::new(s.cutoff_hz, frame_rate_hz),
            frame_dt_s: 1.0 / frame_rate_hz,
            lookback_frames: frames(s.lookback_s),
            fit_frames: frames(s.fit_s),
            kalman: s.kalman_model,
            noise: (s.causal == CausalMethod::Kalman)
                .then(|| Arc::new(NoiseHistory::from_recording(recording, s.kalman_model))),
        })
    }

    /// Checks ranges that do not depend on the frame rate.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("step_s", self.step_s),
            ("history_s", self.history_s),
            ("future_s", self.future_s),
            ("stride_s", self.stride_s),
            (
                "train_stride_s",
                self.train_stride_s.unwrap_or(self.stride_s),
            ),
            ("split.block_s", self.split.block_s),
            ("smoothing.cutoff_hz", self.smoothing.cutoff_hz),
            ("smoothing.fit_s", self.smoothing.fit_s),
        ];
        if self.max_input_bytes == 0 {
            return Err(DataError::Config {
                field: "max_input_bytes".to_owned(),
                message: "must be at least 1 byte".to_owned(),
            });
        }
        if !(self.smoothing.lookback_s.is_finite() && self.smoothing.lookback_s >= 0.0) {
            return Err(DataError::Config {
                field: "smoothing.lookback_s".to_owned(),
                message: format!("must be 0 or more, got {}", self.smoothing.lookback_s),
            });
        }
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(DataError::Config {
                    field: field.to_owned(),
                    message: format!("must be a positive number, got {v}"),
                });
            }
        }
        let s = &self.split;
        let fractions_ok = (0.0..=1.0).contains(&s.train_fraction)
            && (0.0..=1.0).contains(&s.val_fraction)
            && s.train_fraction + s.val_fraction <= 1.0 + 1e-9;
        if !fractions_ok {
            return Err(DataError::Config {
                field: "split.train_fraction".to_owned(),
                message: format!(
                    "train {} and val {} must be in [0, 1] and sum to at most 1",
                    s.train_fraction, s.val_fraction
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_protocol_in_frames() {
        let c = DataConfig::default();
        assert_eq!(c.history_len(), 16);
        assert_eq!(c.future_len(), 25);
        assert_eq!(c.time_protocol(), TimeProtocol::PAPER);
        let p = c.protocol(25.0).unwrap();
        assert_eq!(
            p,
            FrameProtocol {
                step_frames: 5,
                history_len: 16,
                future_len: 25,
                stride_frames: 25,
                train_stride_frames: 25,
                block_frames: 1500,
                history: HistorySmoothing::AsRead,
            }
        );
        let p = c.protocol(10.0).unwrap();
        assert_eq!((p.step_frames, p.stride_frames), (2, 10));
    }

    #[test]
    fn step_that_is_not_whole_frames_is_rejected() {
        let c = DataConfig {
            step_s: 0.15,
            ..DataConfig::default()
        };
        let err = c.protocol(25.0).unwrap_err();
        assert!(err.to_string().contains("step_s"), "{err}");
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let err = toml::from_str::<DataConfig>("step = 0.2").unwrap_err();
        assert!(err.to_string().contains("step"), "{err}");
    }
}
