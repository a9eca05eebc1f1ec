//! Inference for the risk side: load a run, then predict many targets in one batched call.

use std::path::Path;

use trajrisk_core::{HorizonMetrics, Prediction};

use crate::calibration::{self, Calibration, ScaleRule};
use crate::config::RunConfig;
use crate::engine::Engine;
use crate::error::ModelError;
use crate::inputs::{InputError, Normalization, SampleArrays};
use crate::model::CspGanLstm;
use crate::train::{self, files};

/// One target's manoeuvre modes, in the network's order (see [`Predictor::mode_names`]):
/// each mode's probability and its law; one mode of probability 1 for a network without the
/// manoeuvre head. [`Predictor::predict_probable_modes`] leaves the improbable modes out.
#[derive(Debug, Clone, PartialEq)]
pub struct ModePrediction {
    /// Probability of each mode (they sum to 1 over every mode).
    pub probability: Vec<f64>,
    /// Each mode's prediction, in the target's frame at t0 like [`Predictor::predict`]'s.
    pub modes: Vec<Prediction>,
}

impl ModePrediction {
    /// Index of the most probable mode (the first on ties).
    pub fn most_probable(&self) -> usize {
        (0..self.probability.len()).fold(0, |best, m| {
            if self.probability[m] > self.probability[best] {
                m
            } else {
                best
            }
        })
    }
}

/// A trained model ready to predict.
#[derive(Debug)]
pub struct Predictor {
    /// The run's configuration.
    pub config: RunConfig,
    engine: Engine,
    params: Vec<f32>,
    norm: Normalization,
    calibration: Option<Calibration>,
    /// Where the weights came from, for errors.
    weights_path: std::path::PathBuf,
}

impl Predictor {
    /// Loads `model.safetensors`, the configuration, the normalisation and, when there is
    /// one, `calibration.json` of a run directory (without it the network's Gaussians are the law; see
    /// [`crate::calibration`] for why that is not an error). Batches of up to `max_batch`
    /// targets run in one call, split over the rayon threads.
    pub fn load(run: &Path, max_batch: usize) -> Result<Self, ModelError> {
        let config = train::read_config(run)?;
        let norm = train::read_normalization(run, &config.model)?;
        let engine = Self::engine(&config, max_batch);
        let weights_path = run.join(files::WEIGHTS);
        let params = train::read_weights(&weights_path, &engine.model)?;
        let calibration = Calibration::read(run)?;
        if let Some(c) = &calibration {
            c.check(
                &run.join(calibration::FILE),
                config.model.future_len,
                config.model.step_s,
            )?;
        }
        Ok(Self {
            config,
            engine,
            params,
            norm,
            calibration,
            weights_path,
        })
    }

    /// A predictor from parts already in memory.
    pub fn from_parts(
        config: RunConfig,
        params: Vec<f32>,
        norm: Normalization,
        max_batch: usize,
    ) -> Self {
        let engine = Self::engine(&config, max_batch);
        debug_assert_eq!(params.len(), engine.model.num_params());
        Self {
            config,
            engine,
            params,
            norm,
            calibration: None,
            weights_path: std::path::PathBuf::from("(weights in memory)"),
        }
    }

    /// The same predictor with `calibration`'s law applied to every prediction
    /// (`None`: the network's own sigmas).
    pub fn with_calibration(mut self, calibration: Option<Calibration>) -> Self {
        self.calibration = calibration;
        self
    }

    /// Fits the variance scales of this predictor's weights on the samples `indices` of
    /// `arrays` (normally the validation split) by `rule`, and applies them from now on.
    /// Returns them; [`Calibration::write`] saves them.
    pub fn calibrate(
        &mut self,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        rule: ScaleRule,
    ) -> Result<Calibration, ModelError> {
        arrays.validate()?;
        arrays.check_config(&self.config.model)?;
        let c = train::fit_calibration(
            &mut self.engine,
            &self.params,
            &self.norm,
            arrays,
            indices,
            rule,
        )?;
        self.calibration = Some(c.clone());
        Ok(c)
    }

    /// The variance scales applied to the predictions, if the run has them.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    fn engine(config: &RunConfig, max_batch: usize) -> Engine {
        let threads = rayon::current_num_threads().max(1);
        let max_batch = max_batch.max(1);
        Engine::new(&config.model, max_batch, max_batch.div_ceil(threads))
    }

    /// Predicts every sample of `inputs` (their `fut` is ignored): one [`Prediction`] per
    /// target, positions in that target's OV-centred road frame at t0 (add the target's
    /// position at t0 for the road frame).
    pub fn predict(&mut self, inputs: &SampleArrays<'_>) -> Result<Vec<Prediction>, ModelError> {
        let all: Vec<usize> = (0..inputs.n).collect();
        self.predict_indices(inputs, &all)
    }

    /// Predicts the samples `indices` of `inputs` (a split of a cache, say), in that order,
    /// without copying them out; see [`Self::predict`].
    pub fn predict_indices(
        &mut self,
        inputs: &SampleArrays<'_>,
        indices: &[usize],
    ) -> Result<Vec<Prediction>, ModelError> {
        // The most probable mode alone is decoded.
        let mut out = self.each_target(inputs, indices, f64::INFINITY, |model, ws, row| {
            model.mode_prediction(ws, row, model.most_probable_mode(ws, row))
        })?;
        for (p, &sample) in out.iter_mut().zip(indices) {
            self.apply_law(p, sample)?;
        }
        Ok(out)
    }

    /// Runs the inference pass over the samples `indices` of `inputs` (their `fut` ignored;
    /// shapes, protocol and indices checked first) and reads each target's result with
    /// `read(model, workspace, row)`, in order; the pass decodes the modes at least
    /// `min_probability` probable and each target's most probable one (see
    /// [`crate::model::Workspace::decode_modes_above`]).
    fn each_target<T>(
        &mut self,
        inputs: &SampleArrays<'_>,
        indices: &[usize],
        min_probability: f64,
        mut read: impl FnMut(&CspGanLstm, &crate::model::Workspace, usize) -> T,
    ) -> Result<Vec<T>, ModelError> {
        let arrays = SampleArrays {
            fut: None,
            ..*inputs
        };
        arrays.validate()?;
        arrays.check_config(&self.config.model)?;
        if let Some(&index) = indices.iter().find(|&&i| i >= arrays.n) {
            return Err(InputError::Index { index, n: arrays.n }.into());
        }
        let mut out = Vec::with_capacity(indices.len());
        for batch in indices.chunks(self.engine.max_batch()) {
            self.engine.forward_visit(
                &self.params,
                &self.norm,
                &arrays,
                batch,
                min_probability,
                |model, ws, idx| {
                    out.extend((0..idx.len()).map(|row| read(model, ws, row)));
                },
            );
        }
        Ok(out)
    }

    /// Applies the run's calibrated law to `p` (sample `sample`'s prediction), refusing a
    /// prediction that is not finite.
    fn apply_law(&self, p: &mut Prediction, sample: usize) -> Result<(), ModelError> {
        if let Some(c) = &self.calibration {
            c.apply_prediction(p);
        }
        if p.steps.iter().all(train::gaussian_is_finite) {
            Ok(())
        } else {
            Err(ModelError::NonFinitePrediction {
                path: self.weights_path.clone(),
                sample,
            })
        }
    }

    /// Modes each prediction has: 6 with the manoeuvre head, else 1.
    pub fn modes(&self) -> usize {
        self.config.model.manoeuvres.modes()
    }

    /// The modes' names in order: `lateral/longitudinal` (`"keep/normal"`, `"left/normal"`,
    /// ..., `"right/braking"`), or `["all"]` without the manoeuvre head.
    pub fn mode_names(&self) -> Vec<String> {
        if self.modes() == 1 {
            return vec!["all".to_owned()];
        }
        (0..self.modes())
            .filter_map(trajrisk_data::manoeuvre::mode_name)
            .collect()
    }

    /// Predicts every sample of `inputs` with all its modes and their probabilities, each
    /// mode with the run's calibrated law; see [`Self::predict`] for the frame.
    pub fn predict_modes(
        &mut self,
        inputs: &SampleArrays<'_>,
    ) -> Result<Vec<ModePrediction>, ModelError> {
        self.predict_probable_modes(inputs, 0.0)
    }

    /// [`Self::predict_modes`] with only each target's modes at least `min_probability`
    /// probable, and its most probable one whatever its probability, in the network's order:
    /// the decoder runs over those alone (a scene's risk leaves out its improbable modes).
    /// The probabilities are the network's, so they sum to 1 less the modes left out.
    pub fn predict_probable_modes(
        &mut self,
        inputs: &SampleArrays<'_>,
        min_probability: f64,
    ) -> Result<Vec<ModePrediction>, ModelError> {
        let all: Vec<usize> = (0..inputs.n).collect();
        let mut out = self.each_target(inputs, &all, min_probability, |model, ws, row| {
            let decoded: Vec<usize> = (0..CspGanLstm::decoded_modes(ws))
                .filter(|&mode| CspGanLstm::is_decoded(ws, row, mode))
                .collect();
            ModePrediction {
                probability: decoded
                    .iter()
                    .map(|&mode| model.mode_probability(ws, row, mode))
                    .collect(),
                modes: decoded
                    .iter()
                    .map(|&mode| model.mode_prediction(ws, row, mode))
                    .collect(),
            }
        })?;
        for (sample, target) in out.iter_mut().enumerate() {
            if !target.probability.iter().all(|v| v.is_finite()) {
                return Err(ModelError::NonFinitePrediction {
                    path: self.weights_path.clone(),
                    sample,
                });
            }
            for p in &mut target.modes {
                self.apply_law(p, sample)?;
            }
        }
        Ok(out)
    }

    /// Predicts every target of in-memory sample buffers whose points are `step_s` apart (one
    /// scene's targets, say) in one batched call; see [`Self::predict`] for the frame.
    pub fn predict_buffers(
        &mut self,
        buffers: &trajrisk_data::samples::SampleBuffers,
        step_s: f64,
    ) -> Result<Vec<Prediction>, ModelError> {
        self.predict(&SampleArrays::from_buffers(buffers, step_s))
    }

    /// Scores samples `indices` of `arrays` with the shared metrics.
    pub fn evaluate(
        &mut self,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
    ) -> Result<HorizonMetrics, ModelError> {
        arrays.validate()?;
        arrays.check_config(&self.config.model)?;
        train::evaluate(
            &mut self.engine,
            &self.params,
            &self.norm,
            arrays,
            indices,
            self.calibration.as_ref(),
        )
        .map_err(|e| match e {
            ModelError::NonFinitePrediction { sample, .. } => ModelError::NonFinitePrediction {
                path: self.weights_path.clone(),
                sample,
            },
            other => other,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ModelConfig;
    use crate::model::CspGanLstm;
    use crate::synthetic::OwnedSamples;

    #[test]
    fn batched_predictions_equal_one_by_one_and_are_valid() {
        let model = ModelConfig::tiny();
        let s = OwnedSamples::highway(7, model.history_len, model.future_len, 5);
        let norm = Normalization::fit(&s.arrays(), &[0, 1, 2, 3, 4, 5, 6], &model);
        let params = CspGanLstm::new(&model).init_params(4);
        let config = RunConfig {
            model,
            ..RunConfig::default()
        };
        let mut batched = Predictor::from_parts(config.clone(), params.clone(), norm.clone(), 4);
        let all = batched.predict(&s.arrays()).unwrap();
        assert_eq!(all.len(), 7);
        assert!(
            all.iter()
                .all(|p| p.steps.len() == 5 && p.steps.iter().all(|g| g.is_valid()))
        );
        assert_eq!(batched.predict_buffers(&s.buffers, s.step_s).unwrap(), all);
        // A subset in any order is the same windows predicted from copies of them alone.
        let subset = [5, 0, 3];
        let picked = batched.predict_indices(&s.arrays(), &subset).unwrap();
        let copied = batched.predict(&s.select(&subset).arrays()).unwrap();
        assert_eq!(picked.len(), 3);
        for (a, b) in picked.iter().zip(&copied) {
            for (x, y) in a.steps.iter().zip(&b.steps) {
                assert!(
                    (x.mu_y_m - y.mu_y_m).abs() < 1e-5 && (x.sigma_x_m - y.sigma_x_m).abs() < 1e-5
                );
            }
        }
        let err = batched
            .predict_indices(&s.arrays(), &[1, 7])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("sample index 7") && err.contains("7 samples"),
            "{err}"
        );
        let mut single = Predictor::from_parts(config, params, norm, 1);
        for (i, want) in all.iter().enumerate() {
            let one = s.select(&[i]);
            let got = single.predict(&one.arrays()).unwrap();
            for (a, b) in got[0].steps.iter().zip(&want.steps) {
                assert!(
                    (a.mu_x_m - b.mu_x_m).abs() < 1e-5 && (a.sigma_y_m - b.sigma_y_m).abs() < 1e-5
                );
            }
        }
    }
}
