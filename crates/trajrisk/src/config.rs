//! Run configurations: one TOML file with a table per crate (`[data]`, `[model]`, `[train]`,
//! `[risk]`). The file is parsed once into the crates' typed config structs, which reject
//! unknown fields, so a typo is an error naming the file, line, column and key rather than a
//! silently ignored setting.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use trajrisk_core::TimeProtocol;
use trajrisk_data::DataConfig;
use trajrisk_model::config::{ModelConfig, RunConfig, TrainConfig};
use trajrisk_risk::RiskConfig;

/// Top-level tables a run configuration may hold.
pub const TABLES: [&str; 4] = ["data", "model", "train", "risk"];

/// The keys of `[model]` that are the time protocol (and their older names). The protocol is
/// the training cache's; `[model]` may restate it (and is then checked against the cache).
const PROTOCOL_KEYS: [(&str, &str); 3] = [
    ("step_s", "step_s"),
    ("history_len", "history_steps"),
    ("future_len", "future_steps"),
];

/// The 1-based line on which `key` is assigned (`key = ...`), if any.
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|line| {
            line.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}

/// The file as the crates' config structs (each table's defaults where the file has none).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Tables {
    #[serde(default)]
    data: DataConfig,
    #[serde(default)]
    model: ModelConfig,
    #[serde(default)]
    train: TrainConfig,
    #[serde(default)]
    risk: RiskConfig,
}

/// A run configuration, read and typed once.
#[derive(Debug, Clone, Default)]
pub struct RunFile {
    /// Where it was read from (`None`: no file, every crate's defaults).
    pub path: Option<PathBuf>,
    tables: Tables,
    /// The time-protocol keys `[model]` sets, by their current names.
    model_protocol_keys: Vec<&'static str>,
}

impl RunFile {
    /// Reads and types the configuration at `path` (the defaults when there is none).
    pub fn load(path: Option<&Path>) -> Result<Self> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading configuration {}", path.display()))?;
        // toml's message carries the line, the column and the key.
        let tables: Tables = toml::from_str(&text).with_context(|| {
            format!(
                "{}: not a valid run configuration (tables: {})",
                path.display(),
                TABLES.join(", ")
            )
        })?;
        // Ranges are checked here too, not only when a command first uses the table, so that
        // a bad value is refused before anything runs, with the file and the line it is on.
        if let Err(e) = tables.risk.validate() {
            let message = e.to_string();
            let line = message
                .split_whitespace()
                .next()
                .and_then(|field| line_of_key(&text, field.rsplit('.').next().unwrap_or(field)));
            let at = line.map(|n| format!(" line {n}:")).unwrap_or_default();
            anyhow::bail!("{}:{at} [risk] {message}", path.display());
        }
        let raw: toml::Table =
            toml::from_str(&text).with_context(|| format!("{}: not valid TOML", path.display()))?;
        let model = raw.get("model").and_then(toml::Value::as_table);
        let model_protocol_keys = PROTOCOL_KEYS
            .iter()
            .filter(|(key, old)| {
                model.is_some_and(|m| m.contains_key(*key) || m.contains_key(*old))
            })
            .map(|(key, _)| *key)
            .collect();
        Ok(Self {
            path: Some(path.to_owned()),
            tables,
            model_protocol_keys,
        })
    }

    /// `[data]`.
    pub fn data(&self) -> &DataConfig {
        &self.tables.data
    }

    /// `[risk]`.
    pub fn risk(&self) -> &RiskConfig {
        &self.tables.risk
    }

    /// `[model]` and `[train]` as a run configuration, its time protocol that of the cache it
    /// trains on (`cache`) wherever `[model]` does not state it. A stated value is kept, so
    /// that training refuses a cache it contradicts, naming both.
    pub fn run_config(&self, cache: TimeProtocol) -> RunConfig {
        let mut model = self.tables.model.clone();
        let sets = |key| self.model_protocol_keys.contains(&key);
        if !sets("step_s") {
            model.step_s = cache.step_s;
        }
        if !sets("history_len") {
            model.history_len = cache.history_len;
        }
        if !sets("future_len") {
            model.future_len = cache.future_len;
        }
        RunConfig {
            model,
            train: self.tables.train.clone(),
            data: None,
        }
    }

    /// Table `name` as `T` (for callers that pick a table by name).
    pub fn table<T: DeserializeOwned>(&self, name: &str) -> Result<T> {
        let value = match name {
            "data" => toml::Value::try_from(&self.tables.data),
            "model" => toml::Value::try_from(&self.tables.model),
            "train" => toml::Value::try_from(&self.tables.train),
            "risk" => toml::Value::try_from(&self.tables.risk),
            _ => anyhow::bail!(
                "unknown table `[{name}]` (expected one of {})",
                TABLES.join(", ")
            ),
        }?;
        Ok(value.try_into()?)
    }
}

/// Reads table `name` of the configuration at `path` (the crate's defaults when the file has
/// no such table, or when there is no file).
pub fn load_table<T: DeserializeOwned>(path: Option<&Path>, name: &str) -> Result<T> {
    RunFile::load(path)?.table(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    #[test]
    fn a_wrong_value_names_file_line_column_and_key() {
        let (_d, path) = file("[data]\nstride_s = 1.0\nstep_s = \"fast\"\n");
        let err = format!("{:#}", RunFile::load(Some(&path)).unwrap_err());
        assert!(err.contains("run.toml"), "{err}");
        assert!(err.contains("line 3, column 10"), "{err}");
        assert!(err.contains("step_s"), "{err}");
        let (_d, path) = file("[dta]\nstep_s = 0.2\n");
        let err = format!("{:#}", RunFile::load(Some(&path)).unwrap_err());
        assert!(err.contains("line 1") && err.contains("dta"), "{err}");
    }

    #[test]
    fn the_protocol_comes_from_the_cache_unless_model_states_it() {
        let cache = TimeProtocol {
            step_s: 0.24,
            ..TimeProtocol::PAPER
        };
        let (_d, path) = file("[model]\nencoder_size = 8\n");
        let run = RunFile::load(Some(&path)).unwrap().run_config(cache);
        assert_eq!(run.model.protocol(), cache);
        assert_eq!(run.model.encoder_size, 8);
        // Stated (also by its older name): kept, for training to check against the cache.
        let (_d, path) = file("[model]\nstep_s = 0.2\nhistory_steps = 16\n");
        let run = RunFile::load(Some(&path)).unwrap().run_config(cache);
        assert_eq!(run.model.protocol(), TimeProtocol::PAPER);
        let no_file = RunFile::load(None).unwrap().run_config(cache);
        assert_eq!(no_file.model.protocol(), cache);
    }

    #[test]
    fn risk_values_out_of_range_are_refused_at_load_with_file_line_and_key() {
        for (text, line, key) in [
            (
                "[risk]\nsigma_ttc_s = 1.0\nadmissible_rise = nan\n",
                3,
                "admissible_rise",
            ),
            ("# c\n[risk]\nweight_ttc = -0.5\n", 3, "weight_ttc"),
            (
                "[risk]\n[risk.default_size]\nlength_m = 0\nwidth_m = 1.8\n",
                3,
                "length_m",
            ),
        ] {
            let (_d, path) = file(text);
            let err = format!("{:#}", RunFile::load(Some(&path)).unwrap_err());
            assert!(
                err.contains(&format!("{}: line {line}: [risk]", path.display()))
                    && err.contains(key),
                "{err}"
            );
        }
        // In range: loads.
        let (_d, path) = file("[risk]\nadmissible_rise = 0.05\n");
        assert_eq!(
            RunFile::load(Some(&path)).unwrap().risk().admissible_rise,
            0.05
        );
    }

    #[test]
    fn tables_by_name_are_the_typed_ones() {
        let (_d, path) = file("[risk]\naccel_step_mps2 = 0.5\n");
        let risk: RiskConfig = load_table(Some(&path), "risk").unwrap();
        assert_eq!(risk.accel_step_mps2, 0.5);
        let data: DataConfig = load_table(Some(&path), "data").unwrap();
        assert_eq!(data, DataConfig::default());
    }

    #[test]
    fn without_a_file_training_gets_the_shipped_recipe_and_paper_toml_the_paper() {
        use trajrisk_model::config::{Manoeuvres, ModelConfig, TargetMode};
        let cache = ModelConfig::default().protocol();
        let recipe = RunFile::load(None).unwrap().run_config(cache).model;
        assert_eq!(recipe.target, TargetMode::CvResidual);
        assert_eq!(recipe.min_sigma_m, 0.02);
        let paper_file =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper.toml");
        let paper = RunFile::load(Some(&paper_file)).unwrap();
        let model = paper.run_config(cache).model;
        assert_eq!(model, ModelConfig::paper());
        assert_eq!(model.manoeuvres, Manoeuvres::None);
        assert_eq!(
            paper.risk().decision,
            trajrisk_risk::config::DecisionRule::MeanContact
        );
    }
}
