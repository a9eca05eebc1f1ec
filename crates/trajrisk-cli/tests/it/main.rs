//! End-to-end tests of the `trajrisk` binary: argument handling, JSON shapes, exit codes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod artefacts;
mod assess;
mod data;
mod installed;
mod kills;
mod model;
mod protocol;
mod replay;
mod risk;
mod screen;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the built binary with `args`.
pub fn trajrisk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trajrisk"))
        .args(args)
        .output()
        .expect("running trajrisk")
}

/// `testdata/<rel>` of the repository.
pub fn testdata(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(rel)
}

/// `p` as a command-line argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The shipped simulated-highD model directory, `models/csp-gan-lstm-highd-sim`.
pub fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/csp-gan-lstm-highd-sim")
}

/// Stdout as JSON, failing with stderr on a non-zero exit.
pub fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

/// `trajrisk prepare` of the highD recordings in `input` into `out`, with the `[data]` of
/// `config` where one is given: its JSON summary, failing with stderr if it fails.
pub fn prepare_highd(input: &Path, out: &Path, config: Option<&Path>) -> serde_json::Value {
    let mut args = vec![
        "prepare",
        "--format",
        "highd",
        "--input",
        s(input),
        "--out",
        s(out),
    ];
    if let Some(c) = config {
        args.extend(["--config", s(c)]);
    }
    args.push("--json");
    json_of(&trajrisk(&args))
}

/// The directory `name` under cargo's per-target scratch directory, emptied of what an earlier
/// run left there, holding `config` as `config.toml` and, in `cache`, the embedded sample
/// (`testdata/highd-sample`) prepared with it; and `prepare`'s JSON summary. For a cache made
/// once per test process (behind a `OnceLock`).
pub fn sample_cache(name: &str, config: &str) -> (PathBuf, serde_json::Value) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config_file = dir.join("config.toml");
    std::fs::write(&config_file, config).unwrap();
    let summary = prepare_highd(
        &testdata("highd-sample"),
        &dir.join("cache"),
        Some(&config_file),
    );
    (dir, summary)
}
