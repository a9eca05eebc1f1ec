//! `assess` through the binary, with the shipped model, on the embedded sample's cut-in scene.

use crate::{json_of, shipped, testdata, trajrisk};

fn assess(extra: &[&str]) -> std::process::Output {
    let sample = testdata("highd-sample");
    let mut args = vec![
        "assess",
        "--format",
        "highd",
        "--input",
        sample.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    trajrisk(&args)
}

#[test]
fn assess_json_figure_and_uncertainty() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().to_str().unwrap();
    let v = json_of(&assess(&[
        "--ego",
        "185",
        "--frame",
        "2427",
        "--samples",
        "8",
        "--out",
        out,
        "--json",
    ]));
    assert_eq!(
        (
            v["recording"].as_i64(),
            v["ego_id"].as_i64(),
            v["frame"].as_i64()
        ),
        (Some(1), Some(185), Some(2427))
    );
    let vehicles = v["vehicles"].as_array().unwrap();
    assert!(vehicles.len() >= 4, "{v}");
    // The cutting-in vehicle 184 is predicted by the model and its errors are reported.
    let cutter = vehicles.iter().find(|x| x["id"] == 184).unwrap();
    assert_eq!(cutter["predicted_by"], "model");
    assert!(cutter["max_long_error_m"].as_f64().unwrap() >= 0.0);
    let risk = &v["risk"];
    assert_eq!(risk["samples"], 8);
    let candidates = risk["candidates"].as_array().unwrap();
    assert_eq!(candidates.len() % 101, 0);
    for c in candidates {
        let p = c["collision_probability"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&p));
        let (r, e) = (
            c["max_risk"].as_f64().unwrap(),
            c["expected_max_risk"].as_f64().unwrap(),
        );
        assert!((0.0..=1.0).contains(&r) && (0.0..=1.0).contains(&e));
        let me = c["max_expected_risk"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&me));
        assert!(c["admissible"].is_boolean());
    }
    // The decision: a recommendation with its flag and reason, the optional behaviours, and
    // every vehicle either in the union or out of reach.
    let rec = &risk["recommended"];
    assert!(
        rec["admissible"].is_boolean() && rec["reason"].is_string(),
        "{rec}"
    );
    assert!(risk["optional"].is_array());
    let counted =
        risk["in_union"].as_array().unwrap().len() + risk["out_of_reach"].as_array().unwrap().len();
    assert_eq!(counted, vehicles.len());
    for ext in ["png", "svg", "json"] {
        let f = d.path().join(format!("assess_1_185_2427.{ext}"));
        assert!(
            std::fs::metadata(&f).unwrap().len() > 1000,
            "{}",
            f.display()
        );
    }
}

#[test]
fn assess_errors_say_which() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().to_str().unwrap();
    let err = |o: std::process::Output| {
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = err(assess(&["--ego", "99999", "--frame", "2427", "--out", out]));
    assert!(
        e.contains("vehicle 99999 does not exist in recording 1"),
        "{e}"
    );
    let e = err(assess(&["--ego", "185", "--frame", "99999", "--out", out]));
    assert!(e.contains("frame 99999 is outside recording 1"), "{e}");
    let e = err(assess(&["--ego", "185", "--frame", "5", "--out", out]));
    assert!(
        e.contains("not in recording 1 at frame 5") && e.contains("2250..=2662"),
        "{e}"
    );
    let e = err(assess(&[
        "--ego", "185", "--frame", "2427", "--out", out, "--run", out,
    ]));
    assert!(e.contains("has no model.safetensors"), "{e}");
    // Weights of another configuration.
    let bad = d.path().join("bad");
    std::fs::create_dir(&bad).unwrap();
    for f in ["model.safetensors", "normalization.json", "config.toml"] {
        std::fs::copy(shipped().join(f), bad.join(f)).unwrap();
    }
    let config = std::fs::read_to_string(bad.join("config.toml")).unwrap();
    std::fs::write(
        bad.join("config.toml"),
        config.replace("encoder_size = 64", "encoder_size = 32"),
    )
    .unwrap();
    // Recorded as intact, so the shapes are what is wrong (not the checksum).
    trajrisk_model::artefact::record_files(
        &bad,
        &["model.safetensors", "normalization.json", "config.toml"],
    )
    .unwrap();
    let e = err(assess(&[
        "--ego",
        "185",
        "--frame",
        "2427",
        "--out",
        out,
        "--run",
        bad.to_str().unwrap(),
    ]));
    assert!(e.contains("shape") && e.contains("expected"), "{e}");
}

#[test]
fn assess_picks_the_shipped_model_of_the_inputs_kind_of_traffic() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().to_str().unwrap();
    let scenario = testdata("commonroad").join("straight_2018a.xml");
    let common = [
        "--ego",
        "10",
        "--frame",
        "20",
        "--samples",
        "2",
        "--out",
        out,
    ];
    let mut real = vec!["assess", "--format", "commonroad", "--input"];
    real.push(scenario.to_str().unwrap());
    real.extend_from_slice(&common);
    let o = trajrisk(&real);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("models/csp-gan-lstm-real-us101"), "{err}");
    // --run overrides the choice, and no note is printed.
    let shipped = shipped();
    real.extend_from_slice(&["--run", shipped.to_str().unwrap()]);
    let o = trajrisk(&real);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && !err.contains("real-us101"), "{err}");
}
