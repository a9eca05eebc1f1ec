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

use std::path::PathBuf;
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
