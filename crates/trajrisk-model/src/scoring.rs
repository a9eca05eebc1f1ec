//! Forward passes over a split of samples: scoring with the shared metrics, and fitting the
//! per-step law of the kept weights.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajrisk_core::metrics::{CALIBRATED_COVERAGE_1SIGMA, CALIBRATED_COVERAGE_2SIGMA};
use trajrisk_core::mixture::{self, Component, ModeAccumulator};
use trajrisk_core::{Gaussian2, HorizonMetrics, MetricsAccumulator};

use crate::calibration::{Calibration, CalibrationFit, ScaleRule};
use crate::engine::Engine;
use crate::error::ModelError;
use crate::inputs::{Normalization, SampleArrays};
use crate::model::CspGanLstm;

/// Draws per window and horizon that place the truth inside or outside a mixture's
/// highest-density regions: the region's mass is then known to about 0.015 (one standard
/// error at mass 0.393), well inside the calibration targets' width.
pub const REGION_DRAWS: usize = 1000;

/// The mixture's figures per horizon, summed over windows.
struct MixtureSums {
    steps: Vec<usize>,
    nll: Vec<f64>,
    within: [Vec<usize>; 2],
    windows: usize,
    modes: ModeAccumulator,
    scratch: Vec<f64>,
    components: Vec<Component>,
}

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
    let calibrated = |k: usize, g: Gaussian2| match calibration {
        Some(c) => c.apply(k, g),
        None => g,
    };
    let mut mix = (engine.model.modes() > 1).then(|| MixtureSums {
        steps: horizons
            .iter()
            .map(|h| (h / config.step_s).round() as usize - 1)
            .collect(),
        nll: vec![0.0; horizons.len()],
        within: [vec![0; horizons.len()], vec![0; horizons.len()]],
        windows: 0,
        modes: ModeAccumulator::new(engine.model.modes()),
        scratch: Vec::with_capacity(REGION_DRAWS),
        components: Vec::new(),
    });
    let mut failure = None;
    for batch in indices.chunks(engine.max_batch()) {
        engine.forward_visit(params, norm, arrays, batch, 0.0, |model, ws, idx| {
            for (row, &i) in idx.iter().enumerate() {
                gaussians.clear();
                for (k, t) in truth.iter_mut().enumerate() {
                    *t = [fut[(i * f + k) * 2] as f64, fut[(i * f + k) * 2 + 1] as f64];
                    gaussians.push(calibrated(k, model.gaussian(ws, row, k)));
                }
                if !gaussians.iter().all(gaussian_is_finite) {
                    // The caller knows which file the weights came from and fills it in.
                    failure.get_or_insert(ModelError::NonFinitePrediction {
                        path: std::path::PathBuf::new(),
                        sample: i,
                    });
                    continue;
                }
                if let Err(e) = acc.add_law(&gaussians, &tails, &truth) {
                    failure.get_or_insert(e.into());
                }
                if let Some(mix) = mix.as_mut() {
                    let window = Window {
                        row,
                        sample: i,
                        labels: arrays.manoeuvre,
                        truth: &truth,
                    };
                    mix.add(model, ws, window, calibration);
                }
            }
        });
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let mut metrics = acc.finish();
    if let Some(mix) = mix {
        let n = mix.windows.max(1) as f64;
        metrics.nll = Some(mix.nll.iter().map(|v| v / n).collect());
        let [one, two] = &mix.within;
        metrics.coverage_1sigma = Some(one.iter().map(|&c| c as f64 / n).collect());
        metrics.coverage_2sigma = Some(two.iter().map(|&c| c as f64 / n).collect());
        metrics.coverage_1sigma_x = None;
        metrics.coverage_1sigma_y = None;
        metrics.modes = Some(mix.modes.finish());
    }
    Ok(metrics)
}

/// One scored window: its row in the pass, its sample index, the labels and its true path.
struct Window<'a> {
    row: usize,
    sample: usize,
    labels: Option<&'a [u8]>,
    truth: &'a [[f64; 2]],
}

impl MixtureSums {
    /// Adds one window: the mixture's NLL and regions at each horizon (every mode with the
    /// run's law, `calibration`), and the modes' figures.
    fn add(
        &mut self,
        model: &CspGanLstm,
        ws: &crate::model::Workspace,
        window: Window<'_>,
        calibration: Option<&Calibration>,
    ) {
        let Window {
            row,
            sample,
            labels,
            truth,
        } = window;
        let calibrated = |k: usize, g: Gaussian2| calibration.map_or(g, |c| c.apply(k, g));
        let tail = |k: usize| calibration.map_or(trajrisk_core::Tail::Gaussian, |c| c.tail(k));
        let modes = CspGanLstm::decoded_modes(ws);
        // Draws seeded by the window, so a score does not depend on the batching.
        let mut rng = ChaCha8Rng::seed_from_u64(sample as u64);
        let mut uniform = || rng.random::<f64>();
        for (h, &k) in self.steps.iter().enumerate() {
            self.components.clear();
            self.components.extend((0..modes).map(|m| Component {
                weight: model.mode_probability(ws, row, m),
                gaussian: calibrated(k, model.mode_gaussian(ws, row, m, k)),
                tail: tail(k),
            }));
            let [x, y] = truth[k];
            self.nll[h] -= mixture::log_density(&self.components, x, y);
            let inside = mixture::in_highest_density_region(
                &self.components,
                x,
                y,
                &[CALIBRATED_COVERAGE_1SIGMA, CALIBRATED_COVERAGE_2SIGMA],
                REGION_DRAWS,
                &mut uniform,
                &mut self.scratch,
            );
            for (w, inside) in self.within.iter_mut().zip(inside) {
                w[h] += usize::from(inside);
            }
        }
        self.windows += 1;
        let means: Vec<Vec<[f64; 2]>> = (0..modes)
            .map(|m| {
                (0..truth.len())
                    .map(|k| {
                        let g = model.mode_gaussian(ws, row, m, k);
                        [g.mu_x_m, g.mu_y_m]
                    })
                    .collect()
            })
            .collect();
        let label = labels.and_then(|l| {
            let (lat, lon) = (l[2 * sample], l[2 * sample + 1]);
            let mode = trajrisk_data::manoeuvre::mode_index(lat, lon)?;
            Some((mode, usize::from(lat)))
        });
        let (lateral_p, _) = model.class_probabilities(ws, row);
        let lateral_p: Vec<f64> = lateral_p.iter().map(|&p| f64::from(p)).collect();
        self.modes.add(
            &means,
            truth,
            label.map(|(mode, lat)| {
                (
                    model.most_probable_mode(ws, row) == mode,
                    &lateral_p[..],
                    lat,
                )
            }),
        );
    }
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
        engine.forward_visit(params, norm, arrays, batch, 0.0, |model, ws, idx| {
            for (row, &i) in idx.iter().enumerate() {
                gaussians.clear();
                // With modes, the law of the window's own manoeuvre (shared by the modes),
                // or the most probable mode's where the manoeuvre is unknown.
                let mode = arrays
                    .manoeuvre
                    .and_then(|l| trajrisk_data::manoeuvre::mode_index(l[2 * i], l[2 * i + 1]))
                    .filter(|_| CspGanLstm::decoded_modes(ws) > 1)
                    .unwrap_or_else(|| model.most_probable_mode(ws, row));
                for (k, t) in truth.iter_mut().enumerate() {
                    *t = [fut[(i * f + k) * 2] as f64, fut[(i * f + k) * 2 + 1] as f64];
                    gaussians.push(model.mode_gaussian(ws, row, mode, k));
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
