//! Checksums of a run directory: `checksums.json` records the size and xxh3-128 of every file
//! a run is loaded from (`config.toml`, `normalization.json`, `model.safetensors`,
//! `checkpoint.safetensors`, and any file added later through [`write_recorded`]); loading
//! checks them, so a file cut short or changed since it was written is an error naming it.
//!
//! Kill safety: a file is replaced in three atomic steps: its new checksum is added beside the
//! old one, the file is replaced, the old checksum is dropped. Whenever the process dies, the
//! file on disk matches one of its recorded checksums, so a resume after a kill never trips
//! over its own half-finished bookkeeping.

use std::path::Path;

use serde::{Deserialize, Serialize};
use trajrisk_data::artefact::{CHECKSUM_ALGORITHM, FileChecksum, IntegrityError};

use crate::checkpoint::write_atomic;
use crate::error::ModelError;

/// File name of the checksum record inside a run directory.
pub const CHECKSUMS_FILE: &str = "checksums.json";
/// Identifies the record's format.
pub const FORMAT: &str = "trajrisk-run-checksums";

/// The content of `checksums.json`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunChecksums {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`CHECKSUM_ALGORITHM`].
    pub algorithm: String,
    /// One entry per file (two, for a moment, while a file is being replaced), sorted by name.
    pub files: Vec<FileChecksum>,
}

impl RunChecksums {
    fn empty() -> Self {
        Self {
            format: FORMAT.to_owned(),
            algorithm: CHECKSUM_ALGORITHM.to_owned(),
            files: Vec::new(),
        }
    }
}

fn format_err(path: &Path, message: String) -> ModelError {
    ModelError::Format {
        path: path.to_owned(),
        message,
    }
}

/// Reads `checksums.json` of `run`; `Ok(None)` when there is none.
pub fn read_checksums(run: &Path) -> Result<Option<RunChecksums>, ModelError> {
    let path = run.join(CHECKSUMS_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(ModelError::io(&path, e)),
    };
    let record: RunChecksums =
        serde_json::from_str(&text).map_err(|e| format_err(&path, e.to_string()))?;
    if record.format != FORMAT || record.algorithm != CHECKSUM_ALGORITHM {
        return Err(format_err(
            &path,
            format!(
                "checksums of format `{}` ({}), expected `{FORMAT}` ({CHECKSUM_ALGORITHM})",
                record.format, record.algorithm
            ),
        ));
    }
    Ok(Some(record))
}

fn write_checksums(run: &Path, record: &mut RunChecksums) -> Result<(), ModelError> {
    record.files.sort_by(|a, b| a.name.cmp(&b.name));
    let path = run.join(CHECKSUMS_FILE);
    let text =
        serde_json::to_string_pretty(record).map_err(|e| format_err(&path, e.to_string()))?;
    write_atomic(&path, format!("{text}\n").as_bytes())
}

/// Writes file `name` of `run` atomically and records its checksum (kill-safe, see the module
/// documentation).
pub fn write_recorded(run: &Path, name: &str, bytes: &[u8]) -> Result<(), ModelError> {
    let new = FileChecksum::of_bytes(name, bytes);
    let mut record = read_checksums(run)?.unwrap_or_else(RunChecksums::empty);
    if !record.files.contains(&new) {
        record.files.push(new.clone());
        write_checksums(run, &mut record)?;
    }
    write_atomic(&run.join(name), bytes)?;
    let before = record.files.len();
    record.files.retain(|f| f.name != name || *f == new);
    if record.files.len() != before {
        write_checksums(run, &mut record)?;
    }
    Ok(())
}

/// Records the checksums of files already in `run` (for a run directory assembled by hand,
/// such as a shipped model), replacing their earlier entries.
pub fn record_files(run: &Path, names: &[&str]) -> Result<(), ModelError> {
    let mut record = read_checksums(run)?.unwrap_or_else(RunChecksums::empty);
    for name in names {
        let new = FileChecksum::of_file(run, name)?;
        record.files.retain(|f| f.name != *name);
        record.files.push(new);
    }
    write_checksums(run, &mut record)
}

/// Reads file `name` of `run` and checks it against `checksums.json`. A run without
/// `checksums.json` (written before trajrisk recorded them) or without an entry for the file is
/// refused: nothing could tell a partial copy from a good one.
pub fn read_verified(run: &Path, name: &str) -> Result<Vec<u8>, ModelError> {
    let record_path = run.join(CHECKSUMS_FILE);
    let record = read_checksums(run)?.ok_or_else(|| ModelError::RunDir {
        path: run.to_owned(),
        message: format!(
            "no {CHECKSUMS_FILE}: not a run directory written by this version of trajrisk (train it again), so its files ({name}) cannot be checked"
        ),
    })?;
    let path = run.join(name);
    let entries: Vec<&FileChecksum> = record.files.iter().filter(|f| f.name == name).collect();
    if entries.is_empty() {
        return Err(IntegrityError::Record {
            path: record_path,
            message: format!("no checksum recorded for `{name}`"),
        }
        .into());
    }
    let bytes = std::fs::read(&path).map_err(|e| ModelError::io(&path, e))?;
    let mut first_problem = None;
    for entry in &entries {
        match entry.verify_bytes(&path, &record_path, &bytes) {
            Ok(()) => return Ok(bytes),
            Err(e) => {
                first_problem.get_or_insert(e);
            }
        }
    }
    Err(first_problem
        .map(ModelError::from)
        .unwrap_or_else(|| ModelError::RunDir {
            path: path.clone(),
            message: "unchecked".to_owned(),
        }))
}

/// Checks files held in memory (an embedded run directory: `(name, label in errors, bytes)`)
/// against `checksums_json`, the content of its `checksums.json` (`record_label` in errors).
pub fn verify_embedded(
    checksums_json: &str,
    record_label: &Path,
    files: &[(&str, &Path, &[u8])],
) -> Result<(), ModelError> {
    let record: RunChecksums = serde_json::from_str(checksums_json)
        .map_err(|e| format_err(record_label, e.to_string()))?;
    for (name, label, bytes) in files {
        trajrisk_data::artefact::find(&record.files, name, record_label)?.verify_bytes(
            label,
            record_label,
            bytes,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recorded_file_reads_back_and_a_changed_one_is_named() {
        let dir = tempfile::tempdir().unwrap();
        write_recorded(dir.path(), "a.json", b"{\"x\": 1}").unwrap();
        write_recorded(dir.path(), "a.json", b"{\"x\": 2}").unwrap();
        assert_eq!(read_verified(dir.path(), "a.json").unwrap(), b"{\"x\": 2}");
        // One entry per file once a replacement has finished.
        let record = read_checksums(dir.path()).unwrap().unwrap();
        assert_eq!(record.files.len(), 1);
        std::fs::write(dir.path().join("a.json"), b"{\"x\": 3}").unwrap();
        let err = read_verified(dir.path(), "a.json").unwrap_err().to_string();
        assert!(err.contains("a.json") && err.contains("changed"), "{err}");
        std::fs::write(dir.path().join("a.json"), b"{").unwrap();
        let err = read_verified(dir.path(), "a.json").unwrap_err().to_string();
        assert!(
            err.contains("1 bytes") && err.contains("cut short"),
            "{err}"
        );
        let err = read_verified(dir.path(), "b.json").unwrap_err().to_string();
        assert!(err.contains("no checksum recorded for `b.json`"), "{err}");
    }

    #[test]
    fn a_file_replaced_halfway_still_matches_one_of_its_entries() {
        // The state a kill between the steps of `write_recorded` leaves: both checksums
        // recorded, the file either old or new.
        let dir = tempfile::tempdir().unwrap();
        write_recorded(dir.path(), "w", b"old").unwrap();
        let mut record = read_checksums(dir.path()).unwrap().unwrap();
        record.files.push(FileChecksum::of_bytes("w", b"new"));
        write_checksums(dir.path(), &mut record).unwrap();
        assert_eq!(read_verified(dir.path(), "w").unwrap(), b"old");
        std::fs::write(dir.path().join("w"), b"new").unwrap();
        assert_eq!(read_verified(dir.path(), "w").unwrap(), b"new");
    }
}
