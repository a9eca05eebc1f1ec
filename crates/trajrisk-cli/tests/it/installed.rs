//! An installed binary finds the shipped model wherever it runs: the binary copied into a
//! directory of its own and run from another one (no repository around either) assesses a
//! scene with the embedded model.

use std::process::Command;

use crate::testdata;

#[test]
fn assess_from_a_copied_binary_in_another_directory_uses_the_embedded_model() {
    let bin_dir = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let bin = bin_dir.path().join("trajrisk");
    std::fs::copy(env!("CARGO_BIN_EXE_trajrisk"), &bin).unwrap();
    // The input is an absolute path; nothing else refers to the build tree.
    let sample = std::fs::canonicalize(testdata("highd-sample")).unwrap();
    let out = Command::new(&bin)
        .current_dir(work.path())
        .args([
            "assess",
            "--format",
            "highd",
            "--input",
            sample.to_str().unwrap(),
            "--ego",
            "185",
            "--frame",
            "2427",
            "--samples",
            "0",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The embedded copy, named by where it comes from; a lookup in the build tree would name
    // the absolute path of that directory instead.
    assert_eq!(v["model"], "models/csp-gan-lstm-highd-sim");
    let cutter = v["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["id"] == 184)
        .unwrap();
    assert_eq!(cutter["predicted_by"], "model");
    // The figure went to the default `out/assess` under the working directory.
    assert!(
        work.path()
            .join("out/assess/assess_1_185_2427.png")
            .is_file()
    );
}
