//! Scoring the physical baselines on a sample cache, with the shared metrics of
//! `trajrisk-core`.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use trajrisk_core::kinematics::{constant_acceleration, constant_velocity};
use trajrisk_core::{HorizonMetrics, MetricsAccumulator, VehicleState};

use crate::cache::SampleCache;
use crate::error::{DataError, Result};
use crate::split::Split;

/// A physical baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Baseline {
    /// Constant velocity from the state at t0.
    Cv,
    /// Constant acceleration from the state at t0.
    Ca,
}

/// The OV's state at t0 of sample `i` (the last history point), in the OV-centred frame.
pub fn state_at_t0(ov_hist: &[f32], history_len: usize, i: usize) -> VehicleState {
    let o = (i * history_len + history_len - 1) * 6;
    let a = &ov_hist[o..o + 6];
    VehicleState::from_array([
        f64::from(a[0]),
        f64::from(a[1]),
        f64::from(a[2]),
        f64::from(a[3]),
        f64::from(a[4]),
        f64::from(a[5]),
    ])
}

/// Scores `baseline` on the samples of `split` (all for `None`).
pub fn score(
    cache: &SampleCache,
    baseline: Baseline,
    split: Option<Split>,
) -> Result<HorizonMetrics> {
    let m = cache.manifest();
    let (h, f, step_s) = (m.history_len, m.future_len, m.config.step_s);
    let horizons: Vec<f64> = (1..)
        .map(f64::from)
        .take_while(|&s| s <= f as f64 * step_s + 1e-9)
        .collect();
    let empty = MetricsAccumulator::new(step_s, f, &horizons).map_err(|e| DataError::Cache {
        path: cache.dir().to_owned(),
        message: e.to_string(),
    })?;
    let ov_hist = cache.ov_hist()?;
    let fut = cache.fut()?;
    let indices = cache.indices(split)?;
    let acc = indices
        .par_chunks(4096)
        .map(|chunk| {
            let mut acc = empty.clone();
            let mut truth = vec![[0.0f64; 2]; f];
            for &i in chunk {
                let s = state_at_t0(ov_hist, h, i);
                let pred = match baseline {
                    Baseline::Cv => constant_velocity(&s, step_s, f),
                    Baseline::Ca => constant_acceleration(&s, step_s, f),
                };
                for (k, t) in truth.iter_mut().enumerate() {
                    let o = (i * f + k) * 2;
                    *t = [f64::from(fut[o]), f64::from(fut[o + 1])];
                }
                acc.add(&pred, &truth).map_err(|e| DataError::Cache {
                    path: cache.dir().to_owned(),
                    message: e.to_string(),
                })?;
            }
            Ok::<_, DataError>(acc)
        })
        .try_reduce(
            || empty.clone(),
            |mut a, b| {
                a.merge(&b);
                Ok(a)
            },
        )?;
    Ok(acc.finish())
}
