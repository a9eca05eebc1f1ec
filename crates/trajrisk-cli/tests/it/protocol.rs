//! The shipped 0.2 s model refuses data sampled at another step, even when the arrays have
//! its shapes (16 history and 25 future points at 0.24 s): `eval` on such a cache and `assess`
//! with such a `[data]` table fail, naming both protocols, instead of scoring nonsense.

use std::path::PathBuf;

use crate::{testdata, trajrisk};

/// 0.24 s steps (6 frames at 25 Hz): 3.6 s of history = 16 points with t0, 6 s of future =
/// 25 points, as the paper's 0.2 s protocol.
const STEP_024: &str = "[data]\nstep_s = 0.24\nhistory_s = 3.6\nfuture_s = 6.0\nstride_s = 10.0\n";

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/csp-gan-lstm-highd-sim")
}

fn names_both(out: &std::process::Output) {
    assert!(!out.status.success(), "must fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("time protocol"), "{err}");
    assert!(err.contains("step_s = 0.2 s"), "{err}");
    assert!(err.contains("step_s = 0.24 s"), "{err}");
}

#[test]
fn the_shipped_model_refuses_a_cache_and_a_scene_of_another_step() {
    let d = tempfile::tempdir().unwrap();
    let config = d.path().join("step-0.24.toml");
    std::fs::write(&config, STEP_024).unwrap();
    let cache = d.path().join("cache");
    let out = trajrisk(&[
        "prepare",
        "--format",
        "highd",
        "--input",
        testdata("highd-sample").to_str().unwrap(),
        "--out",
        cache.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest = std::fs::read_to_string(cache.join("manifest.json")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    assert_eq!(
        (
            manifest["history_len"].as_u64(),
            manifest["future_len"].as_u64()
        ),
        (Some(16), Some(25)),
        "same shapes as the shipped model's"
    );

    let run = shipped();
    names_both(&trajrisk(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--data",
        cache.to_str().unwrap(),
        "--split",
        "all",
    ]));
    names_both(&trajrisk(&[
        "assess",
        "--format",
        "highd",
        "--input",
        testdata("highd-sample").to_str().unwrap(),
        "--ego",
        "185",
        "--frame",
        "2427",
        "--samples",
        "0",
        "--config",
        config.to_str().unwrap(),
        "--out",
        d.path().join("assess").to_str().unwrap(),
    ]));
}
