//! The models shipped in the repository's `models/` directory, embedded in every binary that
//! uses them (the CLI, the Python module), so that an installed binary finds them wherever it
//! runs. Only what prediction reads is embedded: `config.toml`, `normalization.json`,
//! `model.safetensors`, `checksums.json` and, for a calibrated run, `calibration.json` (each
//! directory's README and data manifest stay in the repository).
//!
//! Embedding another model directory `models/NAME` is one line in [`MODELS`]:
//! `shipped_model!("NAME"),`, or `shipped_model!("NAME", calibrated),` when the directory holds
//! a `calibration.json` (a test checks that every embedded model predicts exactly as its
//! directory does, so a forgotten `calibrated` fails it).

use std::path::PathBuf;

use crate::calibration::{self, Calibration};
use crate::checkpoint::Loaded;
use crate::config::RunConfig;
use crate::error::ModelError;
use crate::inputs::Normalization;
use crate::model::CspGanLstm;
use crate::predictor::Predictor;
use crate::train::files;

/// One embedded run directory.
#[derive(Debug, Clone, Copy)]
pub struct ShippedModel {
    /// Directory name under `models/`.
    pub name: &'static str,
    /// `config.toml` (its `[model]` holds the time protocol the model was trained on).
    pub config_toml: &'static str,
    /// `normalization.json`.
    pub normalization_json: &'static str,
    /// `model.safetensors`.
    pub weights: &'static [u8],
    /// `checksums.json`: the three files above are checked against it before use, as a run
    /// directory's are.
    pub checksums_json: &'static str,
    /// `calibration.json`, for a calibrated run (checked against `checksums.json` too).
    pub calibration_json: Option<&'static str>,
}

/// Embeds `models/$name` (the files [`ShippedModel`] holds) at compile time; with
/// `calibrated`, its `calibration.json` too.
macro_rules! shipped_model {
    ($name:literal) => {
        shipped_model!(@files $name, None)
    };
    ($name:literal, calibrated) => {
        shipped_model!(@files $name, Some(include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/",
            $name,
            "/calibration.json"
        ))))
    };
    (@files $name:literal, $calibration:expr) => {
        ShippedModel {
            name: $name,
            config_toml: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/",
                $name,
                "/config.toml"
            )),
            normalization_json: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/",
                $name,
                "/normalization.json"
            )),
            weights: include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/",
                $name,
                "/model.safetensors"
            )),
            checksums_json: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../models/",
                $name,
                "/checksums.json"
            )),
            calibration_json: $calibration,
        }
    };
}

/// Every embedded model; the first is the default.
pub const MODELS: &[ShippedModel] = &[
    shipped_model!("csp-gan-lstm-highd-sim", calibrated),
    shipped_model!("csp-gan-lstm-real-us101", calibrated),
];

/// The default model: the one `assess` and the demo use when no run directory is given.
pub fn default_model() -> &'static ShippedModel {
    &MODELS[0]
}

/// The embedded model called `name`.
pub fn find(name: &str) -> Option<&'static ShippedModel> {
    MODELS.iter().find(|m| m.name == name)
}

impl ShippedModel {
    /// Where the model comes from in the repository (`models/NAME`), for reports.
    pub fn label(&self) -> String {
        format!("models/{}", self.name)
    }

    /// The name of one of its files in errors (`models/NAME/FILE (embedded)`).
    fn file(&self, file: &str) -> PathBuf {
        PathBuf::from(format!("models/{}/{file} (embedded)", self.name))
    }

    /// Checks the embedded files against the embedded `checksums.json` (a file of
    /// `models/NAME` edited without recording its checksum again is refused, as on disk).
    fn verify(&self) -> Result<(), ModelError> {
        let (config, norm, weights, calib) = (
            self.file(files::CONFIG),
            self.file(files::NORMALIZATION),
            self.file(files::WEIGHTS),
            self.file(calibration::FILE),
        );
        let mut checked: Vec<(&str, &std::path::Path, &[u8])> = vec![
            (files::CONFIG, &config, self.config_toml.as_bytes()),
            (
                files::NORMALIZATION,
                &norm,
                self.normalization_json.as_bytes(),
            ),
            (files::WEIGHTS, &weights, self.weights),
        ];
        if let Some(text) = self.calibration_json {
            checked.push((calibration::FILE, &calib, text.as_bytes()));
        }
        crate::artefact::verify_embedded(
            self.checksums_json,
            &self.file(crate::artefact::CHECKSUMS_FILE),
            &checked,
        )
    }

    /// Its run configuration (checksum checked, sizes within the limits).
    pub fn config(&self) -> Result<RunConfig, ModelError> {
        self.verify()?;
        let path = self.file(files::CONFIG);
        let config: RunConfig =
            toml::from_str(self.config_toml).map_err(|e| ModelError::Format {
                path: path.clone(),
                message: e.to_string(),
            })?;
        config
            .validate()
            .map_err(|source| ModelError::Config { path, source })?;
        Ok(config)
    }

    /// A predictor of it, batches of up to `max_batch` targets per call.
    pub fn predictor(&self, max_batch: usize) -> Result<Predictor, ModelError> {
        let config = self.config()?;
        let norm: Normalization =
            serde_json::from_str(self.normalization_json).map_err(|e| ModelError::Format {
                path: self.file(files::NORMALIZATION),
                message: e.to_string(),
            })?;
        norm.validate(&config.model)
            .map_err(|message| ModelError::Invalid {
                path: self.file(files::NORMALIZATION),
                message,
            })?;
        let model = CspGanLstm::new(&config.model);
        let mut params = vec![0.0; model.num_params()];
        let loaded = Loaded::from_bytes(self.weights.to_vec(), &self.file(files::WEIGHTS))?;
        loaded.fill(model.tensor_specs(), "", &mut params)?;
        loaded.check_no_extra(model.tensor_specs(), &[""])?;
        let calibration = match self.calibration_json {
            None => None,
            Some(text) => {
                let path = self.file(calibration::FILE);
                let c: Calibration =
                    serde_json::from_str(text).map_err(|e| ModelError::Format {
                        path: path.clone(),
                        message: e.to_string(),
                    })?;
                c.check(&path, config.model.future_len, config.model.step_s)?;
                Some(c)
            }
        };
        Ok(Predictor::from_parts(config, params, norm, max_batch).with_calibration(calibration))
    }
}

#[cfg(test)]
mod tests {
    use trajrisk_core::TimeProtocol;

    use super::*;
    use crate::synthetic::OwnedSamples;

    #[test]
    fn every_embedded_model_loads_and_predicts_like_its_directory() {
        for shipped in MODELS {
            assert_eq!(find(shipped.name).map(|m| m.name), Some(shipped.name));
            let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../models")
                .join(shipped.name);
            assert_eq!(
                shipped.calibration_json.is_some(),
                dir.join(calibration::FILE).is_file(),
                "{}: embed calibration.json exactly when the directory has one",
                shipped.name
            );
            let mut embedded = shipped.predictor(8).unwrap();
            let mut loaded = Predictor::load(&dir, 8).unwrap();
            let arrays = OwnedSamples::highway_with(5, embedded.config.model.protocol(), 3);
            assert_eq!(
                embedded.predict(&arrays.arrays()).unwrap(),
                loaded.predict(&arrays.arrays()).unwrap(),
                "{}",
                shipped.name
            );
        }
        // Each model's inputs are made as its training cache's were: the smoothing its
        // config.toml records is its data-manifest.json's (for the real-traffic model, trained
        // on causally smoothed CommonRoad tracks, the `window` estimator, which a change of the
        // default estimator must not change; highD-format tracks are read as they are, so the
        // estimator the simulated-traffic model records matters only when it is fed NGSIM or
        // CommonRoad input).
        for shipped in MODELS {
            let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../models")
                .join(shipped.name);
            let text = std::fs::read_to_string(dir.join("data-manifest.json")).unwrap();
            let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
            let trained: trajrisk_data::config::SmoothingConfig =
                serde_json::from_value(manifest["config"]["smoothing"].clone()).unwrap();
            let config = shipped.config().unwrap();
            assert_eq!(config.input_smoothing(), trained, "{}", shipped.name);
            if shipped.name != "csp-gan-lstm-real-us101" {
                continue;
            }
            assert_eq!(
                trained.causal,
                trajrisk_data::causal::CausalMethod::Window,
                "{}",
                shipped.name
            );
        }
        // The default was trained on the paper's protocol (its data-manifest.json: 0.2 s,
        // 16 + 25 points).
        let default = default_model().predictor(8).unwrap();
        assert_eq!(default.config.model.protocol(), TimeProtocol::PAPER);
    }
}
