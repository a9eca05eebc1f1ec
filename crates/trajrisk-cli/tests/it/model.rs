//! `train`, `eval` and `experiment` through the binary, on the embedded sample with a tiny
//! network and budget (shapes and files, not accuracy).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::{json_of, s, sample_cache, trajrisk};

/// 4 history and 5 future steps (a 1 s horizon), t0 every 10 s, split by vehicle id so that
/// every split has windows.
const DATA: &str = "[data]\nhistory_s = 0.6\nfuture_s = 1.0\nstride_s = 10.0\n\
                    [data.split]\nkind = \"legacy\"\n";

/// A tiny network (sizes as `ModelConfig::tiny`) and one epoch per phase on a few samples.
const MODEL: &str = "[model]\nembedding_size = 4\nencoder_size = 5\ndecoder_size = 6\n\
    dyn_embedding_size = 3\nconv1_depth = 4\nconv2_depth = 3\nattention_size = 4\n\
    target = \"cv_residual\"\n\
    [train]\nbatch_size = 16\nshard_size = 8\nrmse_epochs = 1\nnll_epochs = 1\n\
    max_train_samples = 32\nmax_val_samples = 16\n";

/// The embedded sample prepared once per test process (under cargo's per-target scratch
/// directory), with the model config beside it.
fn prepared() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let (dir, v) = sample_cache("model-it", DATA);
        std::fs::write(dir.join("model.toml"), MODEL).unwrap();
        for split in ["train", "val", "test"] {
            assert!(v["windows"][split].as_u64().unwrap() > 0, "{v}");
        }
        dir
    })
}

#[test]
fn train_then_eval_json_and_learning_curve() {
    let d = tempfile::tempdir().unwrap();
    let data = prepared();
    let run = d.path().join("run");
    let out = trajrisk(&[
        "train",
        "--data",
        s(&data.join("cache")),
        "--out",
        s(&run),
        "--config",
        s(&data.join("model.toml")),
        "--threads",
        "1",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for file in [
        "model.safetensors",
        "config.toml",
        "normalization.json",
        "calibration.json",
    ] {
        assert!(run.join(file).is_file(), "{file} missing");
    }
    let metrics = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    assert_eq!(metrics.lines().count(), 2, "one RMSE and one NLL epoch");

    let v = json_of(&trajrisk(&[
        "eval",
        "--run",
        s(&run),
        "--data",
        s(&data.join("cache")),
        "--json",
    ]));
    assert!(v["samples"].as_u64().unwrap() > 0);
    let rmse = v["rmse_m"].as_array().unwrap();
    assert_eq!(
        rmse.len(),
        1,
        "a 1 s horizon has one whole-second point: {v}"
    );
    assert!(rmse[0].as_f64().unwrap().is_finite());
    assert_eq!(v["nll"].as_array().unwrap().len(), 1);
    for key in [
        "coverage_1sigma",
        "coverage_2sigma",
        "coverage_1sigma_x",
        "coverage_1sigma_y",
    ] {
        let c = v[key].as_array().unwrap();
        assert_eq!(c.len(), 1, "{key}: {v}");
        assert!((0.0..=1.0).contains(&c[0].as_f64().unwrap()), "{key}: {v}");
    }
    assert_eq!(v["calibrated"], true, "{v}");
    // The default law falls back to the Gaussian's scale on this tiny validation split (a
    // Student t needs 500 windows).
    assert_eq!(v["law"], "gaussian", "{v}");

    // The law is fitted on the validation split (the maximum-likelihood scale, which scale 1 is
    // a candidate of), so there the calibrated NLL is not above the network's own; without
    // calibration.json the run still loads and says so.
    let nll_val = |run: &std::path::Path| {
        let v = json_of(&trajrisk(&[
            "eval",
            "--run",
            s(run),
            "--data",
            s(&data.join("cache")),
            "--split",
            "val",
            "--json",
        ]));
        (v["nll"][0].as_f64().unwrap(), v["calibrated"].clone())
    };
    let (calibrated, flag) = nll_val(&run);
    assert_eq!(flag, true);
    std::fs::rename(
        run.join("calibration.json"),
        d.path().join("calibration.json"),
    )
    .unwrap();
    let (raw, flag) = nll_val(&run);
    assert_eq!(flag, false);
    assert!(
        calibrated <= raw + 1e-9,
        "calibrated {calibrated} > raw {raw}"
    );
    // `calibrate` writes it again. For the Gaussian, the plain maximum-likelihood scales (no
    // lower bound, no confidence rule) fit the validation NLL at least as well as the default
    // ones that only widen; a Student t by maximum likelihood, whose degrees of freedom reach
    // a near-Gaussian, at least as well as either (to its range's 1e-3).
    let calibrate = |extra: &[&str]| {
        let mut args = vec!["calibrate", "--run", s(&run), "--data"];
        let cache = data.join("cache");
        args.push(s(&cache));
        args.extend_from_slice(extra);
        let out = trajrisk(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (nll, flag) = nll_val(&run);
        assert_eq!(flag, true);
        nll
    };
    let bounded = calibrate(&["--law", "gaussian"]);
    let free = calibrate(&[
        "--law",
        "gaussian",
        "--min-variance-scale",
        "0",
        "--confidence-z",
        "0",
    ]);
    assert!(free <= bounded + 1e-9, "free {free} > bounded {bounded}");
    let t_ml = calibrate(&["--law", "student-t-max-likelihood"]);
    assert!(t_ml <= free + 1e-3, "t {t_ml} > gaussian {free}");

    let out = trajrisk(&["experiment", "curve", "--out", s(&run)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        std::fs::metadata(run.join("learning_curve.png"))
            .unwrap()
            .len()
            > 1000
    );
    let svg = std::fs::read_to_string(run.join("learning_curve.svg")).unwrap();
    assert!(svg.contains("validation") && svg.contains("Nll phase"));
}

#[test]
fn ablation_experiment_writes_table_json_and_plots() {
    let d = tempfile::tempdir().unwrap();
    let data = prepared();
    let out_dir = d.path().join("ablation");
    let out = trajrisk(&[
        "experiment",
        "ablation",
        "--data",
        s(&data.join("cache")),
        "--out",
        s(&out_dir),
        "--config",
        s(&data.join("model.toml")),
        "--seeds",
        "2",
        "--threads",
        "1",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let table = std::fs::read_to_string(out_dir.join("ablation.md")).unwrap();
    let rows: Vec<&str> = table.lines().filter(|l| l.starts_with("| ")).collect();
    // Header, four channel variants, CV, CA (the rule starts with "|-").
    assert_eq!(rows.len(), 7, "{table}");
    assert!(
        rows[0].starts_with("| Models | 1 s | last / CV |"),
        "{}",
        rows[0]
    );
    assert!(rows[1].starts_with("| Channel 1 | ") && rows[1].contains(" ± "));
    assert!(rows[5].starts_with("| Constant velocity | ") && rows[5].ends_with("| 1.00 |"));
    assert!(rows[6].starts_with("| Constant acceleration | "));

    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("ablation.json")).unwrap()).unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 8, "4 variants x 2 seeds");
    assert_eq!(runs[0]["variant"], "channels-1");
    assert_eq!(
        (runs[0]["seed"].as_u64(), runs[1]["seed"].as_u64()),
        (Some(0), Some(1))
    );
    assert_eq!(runs[7]["metrics"]["rmse_m"].as_array().unwrap().len(), 1);
    assert_eq!(v["cv"]["samples"], runs[0]["metrics"]["samples"]);
    for run in runs {
        let dir = Path::new(run["run"].as_str().unwrap());
        assert!(dir.join("learning_curve.png").is_file());
        assert!(dir.join("model.safetensors").is_file());
    }
    assert!(out_dir.join("rmse_over_horizon.png").is_file());
    assert!(out_dir.join("rmse_over_horizon.svg").is_file());

    // Each variant's resolved config carries its channels.
    let one = std::fs::read_to_string(out_dir.join("channels-1/seed-0/config.toml")).unwrap();
    let all = std::fs::read_to_string(out_dir.join("channels-1+2+3/seed-0/config.toml")).unwrap();
    assert!(one.contains("channels = \"1\"") && all.contains("channels = \"1+2+3\""));
}

#[test]
fn experiment_without_data_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let out = trajrisk(&["experiment", "features", "--out", s(d.path())]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--data"));
}
