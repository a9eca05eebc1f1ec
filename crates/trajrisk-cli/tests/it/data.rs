//! `prepare` and `baseline` through the binary.

use crate::{json_of, prepare_highd, testdata, trajrisk};

const SHORT: &str =
    "[data]\nhistory_s = 0.4\nfuture_s = 0.6\nstride_s = 0.2\n[data.split]\nkind = \"legacy\"\n";

fn prepare_tiny(dir: &std::path::Path) -> serde_json::Value {
    let config = dir.join("short.toml");
    std::fs::write(&config, SHORT).unwrap();
    prepare_highd(&testdata("highd-tiny"), &dir.join("cache"), Some(&config))
}

#[test]
fn prepare_json_summary() {
    let d = tempfile::tempdir().unwrap();
    let v = prepare_tiny(d.path());
    // 26 frames; 10 frames of history, 15 of future: t0 = 11 only, for each of 3 vehicles.
    assert_eq!(
        v["windows"]["train"].as_u64().unwrap()
            + v["windows"]["val"].as_u64().unwrap()
            + v["windows"]["test"].as_u64().unwrap(),
        3
    );
    assert_eq!(v["vehicles"], 3);
    assert_eq!(v["dropped"]["incomplete_history"], 6);
    assert_eq!(v["dropped"]["incomplete_future"], 9);
    assert!(v["elapsed_s"].as_f64().unwrap() >= 0.0);
}

#[test]
fn baseline_json_shape_and_exact_zero_on_constant_velocity() {
    let d = tempfile::tempdir().unwrap();
    prepare_tiny(d.path());
    let cache = d.path().join("cache");
    let v = json_of(&trajrisk(&[
        "baseline",
        "--data",
        cache.to_str().unwrap(),
        "--model",
        "cv",
        "--json",
    ]));
    assert_eq!(v["model"], "cv");
    assert_eq!(v["split"], "all");
    assert_eq!(v["samples"], 3);
    // A 0.6 s horizon has no whole-second RMSE point.
    assert_eq!(v["rmse_m"], serde_json::json!([]));
    // Zero up to the rounding of t = k x 0.2 s in binary (0.6000000000000001 s).
    assert!(v["ade_m"].as_f64().unwrap() < 1e-12, "{v}");
    assert!(v["fde_m"].as_f64().unwrap() < 1e-12, "{v}");
}

#[test]
fn errors_name_the_problem_and_exit_non_zero() {
    let d = tempfile::tempdir().unwrap();
    let out = trajrisk(&[
        "baseline",
        "--data",
        d.path().join("nope").to_str().unwrap(),
        "--model",
        "cv",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("manifest.json"), "{err}");

    let config = d.path().join("bad.toml");
    std::fs::write(&config, "[data]\nstep = 0.2\n").unwrap();
    let out = trajrisk(&[
        "prepare",
        "--format",
        "highd",
        "--input",
        testdata("highd-tiny").to_str().unwrap(),
        "--out",
        d.path().join("c").to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("step"), "{err}");
}

#[test]
fn scenes_json_lists_cut_ins_of_the_embedded_sample() {
    let out = trajrisk(&[
        "scenes",
        "--format",
        "highd",
        "--input",
        testdata("highd-sample").to_str().unwrap(),
        "--kind",
        "cut-in",
        "--max",
        "3",
        "--json",
    ]);
    let v = json_of(&out);
    let scenes = v["scenes"].as_array().unwrap();
    assert!(!scenes.is_empty() && scenes.len() <= 3, "{v}");
    for s in scenes {
        assert_eq!(s["recording"], 1);
        assert_eq!(s["kind"], "cut-in");
        assert!(s["ego_id"].as_i64().unwrap() > 0 && s["frame"].as_i64().unwrap() > 0);
        assert!(s["gap_m"].as_f64().unwrap() <= 30.0);
    }
}

/// `--format commonroad` through prepare and baseline: the hand-made straight road, where the
/// lane keeper drives at exactly 10 m/s, so constant velocity is exact for its windows.
#[test]
fn commonroad_prepare_and_baseline() {
    let d = tempfile::tempdir().unwrap();
    let config = d.path().join("short.toml");
    std::fs::write(
        &config,
        "[data]\nhistory_s = 0.4\nfuture_s = 1.0\nstride_s = 0.2\n[data.split]\nkind = \"legacy\"\n[data.smoothing]\ncommonroad = false\n",
    )
    .unwrap();
    let out = d.path().join("cache");
    let v = json_of(&trajrisk(&[
        "prepare",
        "--format",
        "commonroad",
        "--input",
        testdata("commonroad/straight_2018a.xml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["dataset"], "commonroad");
    assert_eq!(v["vehicles"], 2);
    assert_eq!(v["skipped_tracks"]["set_based"], 1);
    assert_eq!(v["skipped_tracks"]["other_obstacles"], 1);
    // 21 states at 10 Hz = 2 s: t0 from 0.4 s to 1.0 s every 0.2 s, for each of 2 vehicles.
    let windows = v["windows"]["train"].as_u64().unwrap()
        + v["windows"]["val"].as_u64().unwrap()
        + v["windows"]["test"].as_u64().unwrap();
    assert_eq!(windows, 8);
    let b = json_of(&trajrisk(&[
        "baseline",
        "--data",
        out.to_str().unwrap(),
        "--model",
        "cv",
        "--json",
    ]));
    assert!(b["rmse_m"][0].as_f64().unwrap() < 1e-4, "{b}");
}
