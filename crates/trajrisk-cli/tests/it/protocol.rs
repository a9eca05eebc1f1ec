//! The shipped 0.2 s model refuses data sampled at another step, even when the arrays have
//! its shapes (16 history and 25 future points at 0.24 s): `eval` on such a cache and `assess`
//! with such a `[data]` table fail, naming both protocols, instead of scoring nonsense.

use std::path::PathBuf;

use crate::{prepare_highd, shipped, testdata, trajrisk};

/// 0.24 s steps (6 frames at 25 Hz): 3.6 s of history = 16 points with t0, 6 s of future =
/// 25 points, as the paper's 0.2 s protocol.
const STEP_024: &str = "[data]\nstep_s = 0.24\nhistory_s = 3.6\nfuture_s = 6.0\nstride_s = 10.0\n";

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
    prepare_highd(&testdata("highd-sample"), &cache, Some(&config));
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

/// A tiny network, one epoch per phase on a few samples (as in `model.rs`).
const TINY: &str = "[model]\nembedding_size = 4\nencoder_size = 5\ndecoder_size = 6\n\
    dyn_embedding_size = 3\nconv1_depth = 4\nconv2_depth = 3\nattention_size = 4\n\
    [train]\nbatch_size = 16\nshard_size = 8\nrmse_epochs = 1\nnll_epochs = 1\n\
    max_train_samples = 32\nmax_val_samples = 16\n";

fn prepare(dir: &std::path::Path, name: &str, data: &str) -> PathBuf {
    let config = dir.join(format!("{name}.toml"));
    std::fs::write(&config, data).unwrap();
    let cache = dir.join(name);
    prepare_highd(&testdata("highd-sample"), &cache, Some(&config));
    cache
}

#[test]
fn train_takes_the_cache_protocol_and_resume_refuses_another() {
    let d = tempfile::tempdir().unwrap();
    // 4 history and 5 future points: 0.2 s steps, and 0.24 s steps.
    let split = "stride_s = 10.0\n[data.split]\nkind = \"legacy\"\n";
    let c02 = prepare(
        d.path(),
        "c02",
        &format!("[data]\nhistory_s = 0.6\nfuture_s = 1.0\n{split}"),
    );
    let c024 = prepare(
        d.path(),
        "c024",
        &format!("[data]\nstep_s = 0.24\nhistory_s = 0.72\nfuture_s = 1.2\n{split}"),
    );
    let model = d.path().join("tiny.toml");
    std::fs::write(&model, TINY).unwrap();
    let run = d.path().join("run");
    let train = |cache: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "train",
            "--data",
            cache.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
            "--config",
            model.to_str().unwrap(),
            "--threads",
            "1",
            "--quiet",
        ];
        args.extend_from_slice(extra);
        trajrisk(&args)
    };
    let out = train(&c02, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // [model] did not state the protocol: the run records the cache's.
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains("history_len = 4") && config.contains("future_len = 5"),
        "{config}"
    );
    let out = train(&c024, &["--resume"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("step_s = 0.2 s") && err.contains("step_s = 0.24 s"),
        "{err}"
    );
    // An experiment scored on a cache of another step stops before training anything.
    let exp = d.path().join("exp");
    let out = trajrisk(&[
        "experiment",
        "ablation",
        "--data",
        c02.to_str().unwrap(),
        "--eval-data",
        c024.to_str().unwrap(),
        "--out",
        exp.to_str().unwrap(),
        "--config",
        model.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--eval-data") && err.contains("step_s = 0.24 s"),
        "{err}"
    );
    assert!(!exp.join("channels-1").exists(), "nothing trained");
}
