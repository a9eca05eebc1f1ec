//! Forward passes over a split of samples: scoring with the shared metrics, and fitting the
//! per-step law of the kept weights.

use trajrisk_core::{HorizonMetrics, MetricsAccumulator};

use crate::calibration::{Calibration, CalibrationFit, ScaleRule};
use crate::engine::Engine;
use crate::error::ModelError;
use crate::inputs::{Normalization, SampleArrays};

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
