//! The model's view of samples (the arrays of the sample cache, borrowed) and the input and
//! target normalisation fitted on the training split.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use trajrisk_core::{ProtocolMismatch, TimeProtocol};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::samples::{OV_FEATURES, SV_FEATURES};

use crate::config::{
    ModelConfig, OV_RAW_FEATURES, SLOT_NAMES, SV_RAW_FEATURES, SV_SLOTS, TargetMode, TargetScale,
};
use crate::error::ModelError;

/// Samples laid out as in the sample cache (see the data crate), borrowed.
///
/// Shapes for `n` samples, `T` history points and `F` future points: `ov_hist [n, T, 6]`,
/// `sv_hist [n, 11, T, 12]`, `sv_mask [n, 11]`, `sv_hist_valid [n, 11, T]`, and, when known,
/// `fut [n, F, 2]`. Frame: OV-centred road frame at t0, metres, m/s, m/s². `T`, `F` and the
/// step between points are the samples' time protocol ([`Self::protocol`]).
#[derive(Debug, Clone, Copy)]
pub struct SampleArrays<'a> {
    /// Number of samples.
    pub n: usize,
    /// The time protocol: step between points, history points (t0 included), future points.
    pub protocol: TimeProtocol,
    /// OV history.
    pub ov_hist: &'a [f32],
    /// SV histories.
    pub sv_hist: &'a [f32],
    /// SV slot occupancy at t0.
    pub sv_mask: &'a [f32],
    /// SV observed per history step.
    pub sv_hist_valid: &'a [f32],
    /// OV future positions, when known.
    pub fut: Option<&'a [f32]>,
    /// Manoeuvre labels `[n, 2]` (lateral, longitudinal; see [`trajrisk_data::manoeuvre`]),
    /// when known: training a network with modes needs them, scoring its manoeuvre accuracy
    /// too.
    pub manoeuvre: Option<&'a [u8]>,
}

/// Errors in the shapes or the time protocol of sample arrays.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    /// An array does not have the length its shape implies.
    #[error("array `{name}` has {got} values, expected {expected}")]
    Length {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    /// A sample index beyond the arrays.
    #[error("sample index {index} is out of range: the arrays hold {n} samples")]
    Index { index: usize, n: usize },
    /// The samples' time protocol is not the model's.
    #[error(transparent)]
    Protocol(#[from] ProtocolMismatch),
    /// A sample cache's manifest does not describe the layout the model reads.
    #[error("{path}: {message}")]
    Layout { path: PathBuf, message: String },
}

impl<'a> SampleArrays<'a> {
    /// A view of in-memory sample buffers whose points are `step_s` apart, e.g. the targets of
    /// one scene from `trajrisk_data::context::target_samples`.
    pub fn from_buffers(buffers: &'a trajrisk_data::samples::SampleBuffers, step_s: f64) -> Self {
        Self {
            n: buffers.len(),
            protocol: TimeProtocol {
                step_s,
                history_len: buffers.history_len,
                future_len: buffers.future_len,
            },
            ov_hist: &buffers.ov_hist,
            sv_hist: &buffers.sv_hist,
            sv_mask: &buffers.sv_mask,
            sv_hist_valid: &buffers.sv_hist_valid,
            fut: Some(&buffers.fut),
            manoeuvre: (buffers.manoeuvre.len() == 2 * buffers.len())
                .then_some(buffers.manoeuvre.as_slice()),
        }
    }

    /// The view of a sample cache (memory-mapped), described by its manifest: the lengths and
    /// the step from the manifest's protocol, the slot and feature names checked against the
    /// ones the model reads.
    pub fn from_cache(cache: &'a SampleCache) -> Result<Self, ModelError> {
        let m = cache.manifest();
        let path = cache.dir().join(trajrisk_data::cache::MANIFEST_FILE);
        let layout = |what: &str, got: &[String], want: &[&str]| {
            if got.iter().map(String::as_str).eq(want.iter().copied()) {
                Ok(())
            } else {
                Err(InputError::Layout {
                    path: path.clone(),
                    message: format!("{what} are {got:?}, the model reads {want:?}"),
                })
            }
        };
        layout("slots", &m.slots, &SLOT_NAMES)?;
        layout("ov_features", &m.ov_features, &OV_FEATURES)?;
        layout("sv_features", &m.sv_features, &SV_FEATURES)?;
        let arrays = Self {
            n: cache.len(),
            protocol: cache.protocol(),
            ov_hist: cache.ov_hist()?,
            sv_hist: cache.sv_hist()?,
            sv_mask: cache.sv_mask()?,
            sv_hist_valid: cache.sv_hist_valid()?,
            fut: Some(cache.fut()?),
            manoeuvre: cache.manoeuvre()?,
        };
        arrays.validate()?;
        Ok(arrays)
    }

    /// The samples' time protocol.
    pub fn protocol(&self) -> TimeProtocol {
        self.protocol
    }

    /// Checks every array's length against `n` and the step counts.
    pub fn validate(&self) -> Result<(), InputError> {
        let (n, t) = (self.n, self.protocol.history_len);
        let check = |name, got: usize, expected: usize| {
            if got == expected {
                Ok(())
            } else {
                Err(InputError::Length {
                    name,
                    expected,
                    got,
                })
            }
        };
        check("ov_hist", self.ov_hist.len(), n * t * OV_RAW_FEATURES)?;
        check(
            "sv_hist",
            self.sv_hist.len(),
            n * SV_SLOTS * t * SV_RAW_FEATURES,
        )?;
        check("sv_mask", self.sv_mask.len(), n * SV_SLOTS)?;
        check("sv_hist_valid", self.sv_hist_valid.len(), n * SV_SLOTS * t)?;
        if let Some(fut) = self.fut {
            check("fut", fut.len(), n * self.protocol.future_len * 2)?;
        }
        if let Some(labels) = self.manoeuvre {
            check("manoeuvre", labels.len(), n * 2)?;
        }
        Ok(())
    }

    /// Checks that the samples have the time protocol of a model configuration; the error
    /// names both.
    pub fn check_config(&self, config: &ModelConfig) -> Result<(), InputError> {
        Ok(config.protocol().check_data(&self.protocol())?)
    }

    /// The OV's state at t0: `[x, y, vx, vy]`.
    pub fn ov_state_t0(&self, sample: usize) -> [f32; 4] {
        let t = self.protocol.history_len;
        let s = &self.ov_hist[(sample * t + t - 1) * OV_RAW_FEATURES..];
        [s[0], s[1], s[2], s[3]]
    }
}

/// The offset the head's means are relative to, per sample and step: zero, or the
/// constant-velocity extrapolation `p(t0) + v(t0) (k + 1) dt`.
pub fn target_base(
    mode: TargetMode,
    arrays: &SampleArrays<'_>,
    sample: usize,
    step_s: f64,
    out: &mut [f32],
) {
    match mode {
        TargetMode::Position => out.fill(0.0),
        TargetMode::CvResidual => {
            let [x, y, vx, vy] = arrays.ov_state_t0(sample);
            for (k, p) in out.chunks_exact_mut(2).enumerate() {
                let dt = ((k + 1) as f64 * step_s) as f32;
                p[0] = x + vx * dt;
                p[1] = y + vy * dt;
            }
        }
    }
}

/// Smallest standard deviation or scale used, so that constant features do not blow up.
const MIN_SCALE: f32 = 1e-2;

/// Per-feature standardisation of the inputs and per-step scale of the targets, fitted on the
/// training split and saved as `normalization.json` in the run directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalization {
    /// Mean of each raw OV feature.
    pub ov_mean: Vec<f32>,
    /// Standard deviation of each raw OV feature.
    pub ov_std: Vec<f32>,
    /// Mean of each raw SV feature over observed steps.
    pub sv_mean: Vec<f32>,
    /// Standard deviation of each raw SV feature over observed steps.
    pub sv_std: Vec<f32>,
    /// What the targets are relative to.
    pub target: TargetMode,
    /// Root mean square of the target (position or residual) per future step and axis,
    /// `[steps][x, y]`, m: the head predicts in these units.
    pub target_scale_m: Vec<[f32; 2]>,
}

impl Normalization {
    /// Identity input transform and unit target scale.
    pub fn identity(future_len: usize, target: TargetMode) -> Self {
        Self {
            ov_mean: vec![0.0; OV_RAW_FEATURES],
            ov_std: vec![1.0; OV_RAW_FEATURES],
            sv_mean: vec![0.0; SV_RAW_FEATURES],
            sv_std: vec![1.0; SV_RAW_FEATURES],
            target,
            target_scale_m: vec![[1.0, 1.0]; future_len],
        }
    }

    /// Checks that this normalisation fits `config` and holds only usable numbers: one mean
    /// and one positive, finite scale per feature, one positive scale per future step and axis,
    /// the same target mode. Returns what is wrong, naming the field.
    pub fn validate(&self, config: &ModelConfig) -> Result<(), String> {
        let groups: [(&str, &[f32], usize, bool); 4] = [
            ("ov_mean", &self.ov_mean, OV_RAW_FEATURES, false),
            ("ov_std", &self.ov_std, OV_RAW_FEATURES, true),
            ("sv_mean", &self.sv_mean, SV_RAW_FEATURES, false),
            ("sv_std", &self.sv_std, SV_RAW_FEATURES, true),
        ];
        for (field, values, len, scale) in groups {
            if values.len() != len {
                return Err(format!(
                    "`{field}` has {} values, expected {len}",
                    values.len()
                ));
            }
            check_numbers(field, values.iter().copied(), scale)?;
        }
        if self.target_scale_m.len() != config.future_len {
            return Err(format!(
                "`target_scale_m` has {} steps, the model predicts {}",
                self.target_scale_m.len(),
                config.future_len
            ));
        }
        check_numbers(
            "target_scale_m",
            self.target_scale_m.iter().flatten().copied(),
            true,
        )?;
        if self.target != config.target {
            return Err(format!(
                "`target` is {:?} but the model's configuration says {:?}",
                self.target, config.target
            ));
        }
        Ok(())
    }

    /// Fits on the samples `indices` of `arrays` (which must carry `fut`).
    pub fn fit(arrays: &SampleArrays<'_>, indices: &[usize], config: &ModelConfig) -> Self {
        let t = arrays.protocol.history_len;
        let mut ov = Moments::new(OV_RAW_FEATURES);
        let mut sv = Moments::new(SV_RAW_FEATURES);
        for &i in indices {
            for step in 0..t {
                ov.add(&arrays.ov_hist[(i * t + step) * OV_RAW_FEATURES..][..OV_RAW_FEATURES]);
            }
            for s in 0..SV_SLOTS {
                for step in 0..t {
                    if arrays.sv_hist_valid[(i * SV_SLOTS + s) * t + step] > 0.5 {
                        let at = ((i * SV_SLOTS + s) * t + step) * SV_RAW_FEATURES;
                        sv.add(&arrays.sv_hist[at..at + SV_RAW_FEATURES]);
                    }
                }
            }
        }
        let f = arrays.protocol.future_len;
        let mut sq = vec![[0.0f64; 2]; f];
        let mut base = vec![0.0f32; f * 2];
        if let Some(fut) = arrays.fut {
            for &i in indices {
                target_base(config.target, arrays, i, config.step_s, &mut base);
                for k in 0..f {
                    for a in 0..2 {
                        let d = (fut[(i * f + k) * 2 + a] - base[k * 2 + a]) as f64;
                        sq[k][a] += d * d;
                    }
                }
            }
        }
        let count = indices.len().max(1) as f64;
        let mut target_scale_m: Vec<[f32; 2]> = sq
            .iter()
            .map(|s| {
                [
                    ((s[0] / count).sqrt() as f32).max(MIN_SCALE),
                    ((s[1] / count).sqrt() as f32).max(MIN_SCALE),
                ]
            })
            .collect();
        if config.target_scale == TargetScale::Global {
            let largest = target_scale_m
                .iter()
                .fold([MIN_SCALE; 2], |a, s| [a[0].max(s[0]), a[1].max(s[1])]);
            target_scale_m.fill(largest);
        }
        let (ov_mean, ov_std) = ov.finish();
        let (sv_mean, sv_std) = sv.finish();
        Self {
            ov_mean,
            ov_std,
            sv_mean,
            sv_std,
            target: config.target,
            target_scale_m,
        }
    }
}

struct Moments {
    n: f64,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
}

impl Moments {
    fn new(dim: usize) -> Self {
        Self {
            n: 0.0,
            sum: vec![0.0; dim],
            sum_sq: vec![0.0; dim],
        }
    }

    fn add(&mut self, x: &[f32]) {
        self.n += 1.0;
        for ((s, q), &v) in self.sum.iter_mut().zip(&mut self.sum_sq).zip(x) {
            *s += v as f64;
            *q += (v as f64) * (v as f64);
        }
    }

    fn finish(&self) -> (Vec<f32>, Vec<f32>) {
        let n = self.n.max(1.0);
        let mean: Vec<f32> = self.sum.iter().map(|s| (s / n) as f32).collect();
        let std = self
            .sum
            .iter()
            .zip(&self.sum_sq)
            .map(|(s, q)| (((q / n) - (s / n).powi(2)).max(0.0).sqrt() as f32).max(MIN_SCALE))
            .collect();
        (mean, std)
    }
}

/// Every value finite, and positive when it is a scale.
fn check_numbers(
    field: &str,
    values: impl Iterator<Item = f32>,
    scale: bool,
) -> Result<(), String> {
    for (k, v) in values.enumerate() {
        if !v.is_finite() {
            return Err(format!("`{field}`[{k}] = {v} is not finite"));
        }
        if scale && v <= 0.0 {
            return Err(format!("`{field}`[{k}] = {v}: a scale must be positive"));
        }
    }
    Ok(())
}
