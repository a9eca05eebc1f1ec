//! `trajrisk risk`: the JSON shape on the example scenes, the figure files, and the errors for
//! malformed scenes.

use std::path::Path;

use crate::{json_of, testdata, trajrisk};

fn run_json(scene: &Path) -> serde_json::Value {
    json_of(&trajrisk(&[
        "risk",
        "--scene",
        scene.to_str().unwrap(),
        "--json",
    ]))
}

#[test]
fn cut_in_prints_one_json_object_of_the_documented_shape() {
    let v = run_json(&testdata("scenes/cut_in.json"));
    let obj = v.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "admissible_rise",
            "candidates",
            "criterion_reference",
            "decision",
            "in_union",
            "max_collision_probability",
            "optional",
            "out_of_reach",
            "recommended",
            "risk_criterion"
        ]
    );
    let candidates = v["candidates"].as_array().unwrap();
    // Lanes 2 and 6 with the ego in lane 2: keep and left, 101 accelerations each.
    assert_eq!(candidates.len(), 2 * 101);
    for c in candidates {
        let mut keys: Vec<&str> = c.as_object().unwrap().keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(
            keys,
            [
                "accel_mps2",
                "admissible",
                "collision_probability",
                "collision_probability_ahead",
                "expected_max_risk",
                "first_contact_id",
                "first_contact_s",
                "lateral",
                "longitudinal",
                "max_expected_risk",
                "max_risk",
                "mean_risk",
                "risk_rise",
                "target_y_m",
                "vehicles"
            ]
        );
        assert!(["keep", "left", "right"].contains(&c["lateral"].as_str().unwrap()));
        let r = c["max_risk"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&r));
        let vehicles = c["vehicles"].as_array().unwrap();
        assert_eq!(vehicles.len(), 3);
        for (k, veh) in vehicles.iter().enumerate() {
            let mut keys: Vec<&str> = veh
                .as_object()
                .unwrap()
                .keys()
                .map(String::as_str)
                .collect();
            keys.sort_unstable();
            assert_eq!(keys, ["collides", "id", "min_distance_m", "ttc_s"]);
            assert_eq!(veh["id"].as_u64().unwrap(), k as u64 + 1);
            let ttc = veh["ttc_s"].as_f64().unwrap();
            assert!((0.0..=5.0).contains(&ttc));
            assert!(veh["min_distance_m"].as_f64().unwrap() >= 0.0);
        }
    }
    assert_eq!(candidates[0]["accel_mps2"].as_f64().unwrap(), -5.0);
    assert_eq!(candidates[1]["accel_mps2"].as_f64().unwrap(), -4.9);
    let rec = &v["recommended"];
    let mut keys: Vec<&str> = rec
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "accel_mps2",
            "admissible",
            "collision_probability",
            "collision_probability_ahead",
            "first_contact_s",
            "lateral",
            "max_risk",
            "reason"
        ]
    );
    // Vehicle 2 is 14 m ahead in the left lane at 25 m/s (3 m/s slower than the ego) and
    // cuts into the ego's lane: keeping the lane at a_x >= 0 closes the 8.8 m bumper gap
    // within the horizon, so no such candidate is admissible, and braking hard is.
    assert_eq!(rec["admissible"], true);
    assert!(rec["reason"].as_str().unwrap().starts_with("admissible"));
    for c in candidates {
        let a = c["accel_mps2"].as_f64().unwrap();
        if c["lateral"] == "keep" && a >= 0.0 {
            assert_eq!(c["admissible"], false, "{c}");
            assert!(c["first_contact_s"].as_f64().is_some(), "{c}");
        }
    }
    let optional = v["optional"].as_array().unwrap();
    assert!(optional.iter().any(|o| o["lateral"] == "keep"
        && o["accel_min_mps2"].as_f64().unwrap() == -5.0
        && o["accel_max_mps2"].as_f64().unwrap() < 0.0));
    // A contact-free candidate exists (braking hard), so the recommendation touches nobody.
    let chosen = candidates
        .iter()
        .find(|c| c["lateral"] == rec["lateral"] && c["accel_mps2"] == rec["accel_mps2"])
        .unwrap();
    for v in chosen["vehicles"].as_array().unwrap() {
        assert!(v["min_distance_m"].as_f64().unwrap() > 0.0, "{chosen}");
    }
    // Accelerating into the cut-in collides with it; braking hard does not.
    let keep_at = |a: f64| {
        candidates
            .iter()
            .find(|c| c["lateral"] == "keep" && c["accel_mps2"].as_f64().unwrap() == a)
            .unwrap()
    };
    assert!(keep_at(3.0)["vehicles"][1]["ttc_s"].as_f64().unwrap() < 5.0);
    assert!(
        keep_at(-5.0)["vehicles"][1]["min_distance_m"]
            .as_f64()
            .unwrap()
            > 0.0
    );
}

#[test]
fn car_following_runs_and_summary_is_readable() {
    let v = run_json(&testdata("scenes/car_following.json"));
    assert_eq!(v["candidates"].as_array().unwrap().len(), 202);
    let out = trajrisk(&[
        "risk",
        "--scene",
        testdata("scenes/car_following.json").to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("recommended:"), "{text}");
    assert!(text.contains("keep") && text.contains("left"), "{text}");
}

#[test]
fn out_dir_gets_png_svg_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("risk");
    let out = trajrisk(&[
        "risk",
        "--scene",
        testdata("scenes/cut_in.json").to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let png = std::fs::read(out_dir.join("risk_maps.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(out_dir.join("risk_maps.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Lane keeping"));
    // The decision is drawn over the maps, and the legend says what the marks mean.
    assert!(svg.contains("outlined: admissible a_x"), "legend missing");
    assert!(svg.contains("time since t0 (s)") && svg.contains("(m/s²)"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("risk.json")).unwrap()).unwrap();
    let maps = json["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 2);
    assert_eq!(maps[0]["risk"].as_array().unwrap().len(), 101);
    assert_eq!(maps[0]["risk"][0].as_array().unwrap().len(), 51);
    assert_eq!(json["time_s"].as_array().unwrap().len(), 51);
    assert_eq!(json["config"]["sigma_lateral_m"].as_f64().unwrap(), 1.6);
    assert_eq!(json["candidates"].as_array().unwrap().len(), 202);
}

/// Runs on a modified copy of the cut-in scene and returns stderr, asserting failure.
fn error_for(edit: impl Fn(&str) -> String) -> String {
    let text = std::fs::read_to_string(testdata("scenes/cut_in.json")).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit must change the scene");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.json");
    std::fs::write(&path, edited).unwrap();
    let out = trajrisk(&["risk", "--scene", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn malformed_scenes_get_errors_naming_the_field() {
    let err = error_for(|s| s.replacen("\"step_s\": 0.2,", "\"step_s\": 0.2", 1));
    assert!(err.contains("expected `,` or `}` at line 4"), "{err}");

    let err = error_for(|s| s.replacen("\"vx_mps\": 28.0,", "", 1));
    assert!(err.contains("ego: missing field `vx_mps`"), "{err}");

    let err = error_for(|s| s.replacen("\"x_m\": 45.0", "\"x_m\": NaN", 1));
    assert!(
        err.contains("others[0].x_m: expected value at line"),
        "{err}"
    );

    let err = error_for(|s| {
        s.replacen(
            "\"width_m\": 2.04,\n   \"predicted\": [[50.2",
            "\"width_m\": -2.04,\n   \"predicted\": [[50.2",
            1,
        )
    });
    assert!(
        err.contains("others[0].width_m must be positive, got -2.04"),
        "{err}"
    );

    let err = error_for(|s| s.replacen("[50.2, 2.0], ", "", 1));
    assert!(
        err.contains("others[0].predicted has 24 points, expected 25"),
        "{err}"
    );

    let err = error_for(|s| s.replacen("\"id\": 2,", "\"id\": \"two\",", 1));
    assert!(err.contains("others[1].id: invalid type"), "{err}");

    let err = error_for(|s| s.replacen("\"horizon_s\"", "\"horizon\": 5, \"horizon_s\"", 1));
    assert!(err.contains("unknown field `horizon`"), "{err}");
}

#[test]
fn bad_config_is_an_error_and_a_config_table_applies() {
    let dir = tempfile::tempdir().unwrap();
    let scene = testdata("scenes/cut_in.json");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[risk]\nsigma_lateral_m = -1.0\n").unwrap();
    let out = trajrisk(&[
        "risk",
        "--scene",
        scene.to_str().unwrap(),
        "--config",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("sigma_lateral_m must be a positive finite number")
            && err.contains(&format!("{}: line 2: [risk]", bad.display())),
        "{err}"
    );

    let coarse = dir.path().join("coarse.toml");
    std::fs::write(&coarse, "[risk]\naccel_step_mps2 = 1.0\n").unwrap();
    let v = json_of(&trajrisk(&[
        "risk",
        "--scene",
        scene.to_str().unwrap(),
        "--config",
        coarse.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["candidates"].as_array().unwrap().len(), 2 * 11);
}
