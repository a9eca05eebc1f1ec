//! Shared helpers of the fuzz targets: a per-process scratch directory (the readers take
//! paths), splitting one input into several files, and the oracle every target applies: an
//! error must name the file it is about.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Separates the files of a multi-file input (a cache, a run directory).
pub const SEP: &[u8] = b"\n%%trajrisk-fuzz%%\n";

/// A scratch directory of this process (on tmpfs when there is one).
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let base = if Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        let dir = base.join(format!("trajrisk-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch directory");
        dir
    })
}

/// Writes `bytes` to `name` inside the scratch directory (or removes it for `None`).
pub fn put(dir: &Path, name: &str, bytes: Option<&[u8]>) -> PathBuf {
    std::fs::create_dir_all(dir).expect("scratch subdirectory");
    let path = dir.join(name);
    match bytes {
        Some(b) => std::fs::write(&path, b).expect("write scratch file"),
        None => {
            let _ = std::fs::remove_file(&path);
        }
    }
    path
}

/// Writes a run directory's `files` (`None`: absent) into `dir` and records the checksums of
/// the present ones, so that the parsers behind the checksum check are reached (the check
/// itself has its own tests in the normal suite). Returns the files' paths, in order.
pub fn put_run_files(dir: &Path, files: &[(&str, Option<&[u8]>)]) -> Vec<PathBuf> {
    let paths = files
        .iter()
        .map(|&(name, bytes)| put(dir, name, bytes))
        .collect();
    put(dir, trajrisk_model::artefact::CHECKSUMS_FILE, None);
    let present: Vec<&str> = files
        .iter()
        .filter(|(_, bytes)| bytes.is_some())
        .map(|&(name, _)| name)
        .collect();
    trajrisk_model::artefact::record_files(dir, &present).expect("record checksums");
    paths
}

/// Splits `data` at [`SEP`] into at most `n` parts (missing parts are `None`).
pub fn split(data: &[u8], n: usize) -> Vec<Option<&[u8]>> {
    let mut parts = Vec::with_capacity(n);
    let mut rest = data;
    while parts.len() + 1 < n {
        match find(rest, SEP) {
            Some(k) => {
                parts.push(Some(&rest[..k]));
                rest = &rest[k + SEP.len()..];
            }
            None => break,
        }
    }
    parts.push(Some(rest));
    parts.resize(n, None);
    parts
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// The oracle: an error must name one of `files` (by file name), so a user can tell which
/// file is wrong.
pub fn assert_names_file(err: &dyn std::fmt::Display, files: &[&Path]) {
    let text = format!("{err:#}");
    let named = files.iter().any(|f| {
        f.file_name()
            .is_some_and(|n| text.contains(&*n.to_string_lossy()))
    });
    assert!(named, "error does not name the file: {text}");
}
