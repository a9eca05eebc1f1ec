//! Run configurations: one TOML file with a table per crate (`[data]`, `[model]`, `[train]`,
//! `[risk]`); each command reads the tables it needs and the crate's config struct rejects
//! unknown fields, so a typo is an error, not a silently ignored setting.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::de::DeserializeOwned;

/// Top-level tables a run configuration may hold.
pub const TABLES: [&str; 4] = ["data", "model", "train", "risk"];

/// Reads table `name` of the configuration at `path` (the crate's defaults when the file has
/// no such table, or when there is no file).
pub fn load_table<T: DeserializeOwned + Default>(path: Option<&Path>, name: &str) -> Result<T> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading configuration {}", path.display()))?;
    let doc: toml::Table =
        toml::from_str(&text).with_context(|| format!("{}: not valid TOML", path.display()))?;
    for key in doc.keys() {
        if !TABLES.contains(&key.as_str()) {
            bail!(
                "{}: unknown table `[{key}]` (expected one of {})",
                path.display(),
                TABLES.join(", ")
            );
        }
    }
    match doc.get(name) {
        None => Ok(T::default()),
        Some(value) => value
            .clone()
            .try_into()
            .with_context(|| format!("{}: in table `[{name}]`", path.display())),
    }
}
