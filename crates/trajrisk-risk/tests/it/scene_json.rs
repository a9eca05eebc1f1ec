//! The scene schema: round trip, defaults and rejected inputs.

use trajrisk_core::scene::{Scene, SceneError};

const EXAMPLE: &str = r#"{ "horizon_s": 5.0, "step_s": 0.2, "lanes_y_m": [2.0, 6.0],
  "ego": { "x_m": 0, "y_m": 2, "vx_mps": 30, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0,
           "length_m": 5.21, "width_m": 2.04 },
  "others": [ { "id": 7, "x_m": 40, "y_m": 2, "vx_mps": 20, "vy_mps": 0, "ax_mps2": 0,
                "ay_mps2": 0, "length_m": 5.21, "width_m": 2.04 } ] }"#;

#[test]
fn example_parses_validates_and_round_trips() {
    let scene: Scene = serde_json::from_str(EXAMPLE).unwrap();
    scene.validate().unwrap();
    assert_eq!(scene.n_steps(), 25);
    assert_eq!(scene.others[0].predicted, None);
    let back: Scene = serde_json::from_str(&serde_json::to_string(&scene).unwrap()).unwrap();
    assert_eq!(back, scene);
}

#[test]
fn optional_fields_may_be_omitted() {
    let text = r#"{ "horizon_s": 1.0, "step_s": 0.5,
        "ego": { "x_m": 0, "y_m": 2, "vx_mps": 30, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 } }"#;
    let scene: Scene = serde_json::from_str(text).unwrap();
    scene.validate().unwrap();
    assert!(scene.others.is_empty() && scene.lanes_y_m.is_none());
}

/// Scene files spelled the step `dt_s` before it was `step_s` everywhere: they still read, and
/// are written back with the one name.
#[test]
fn the_step_reads_under_its_older_name_and_is_written_under_one() {
    let old = EXAMPLE.replace("\"step_s\"", "\"dt_s\"");
    let scene: Scene = serde_json::from_str(&old).unwrap();
    assert_eq!(scene.step_s, 0.2);
    let written = serde_json::to_string(&scene).unwrap();
    assert!(
        written.contains("\"step_s\":0.2") && !written.contains("dt_s"),
        "{written}"
    );
    let both = EXAMPLE.replace("\"step_s\": 0.2", "\"step_s\": 0.2, \"dt_s\": 0.2");
    let err = serde_json::from_str::<Scene>(&both)
        .unwrap_err()
        .to_string();
    assert!(err.contains("duplicate field `step_s`"), "{err}");
}

#[test]
fn malformed_scenes_are_rejected_naming_the_field() {
    let unknown = EXAMPLE.replace("\"step_s\"", "\"dt\": 1, \"step_s\"");
    let err = serde_json::from_str::<Scene>(&unknown)
        .unwrap_err()
        .to_string();
    assert!(err.contains("unknown field `dt`"), "{err}");
    let missing = EXAMPLE.replace("\"vx_mps\": 20, ", "");
    let err = serde_json::from_str::<Scene>(&missing)
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing field `vx_mps`"), "{err}");
    let negative = EXAMPLE.replace("\"width_m\": 2.04 } ]", "\"width_m\": -2.04 } ]");
    let scene: Scene = serde_json::from_str(&negative).unwrap();
    assert_eq!(
        scene.validate(),
        Err(SceneError::NotPositive {
            field: "others[0].width_m".into(),
            value: -2.04
        })
    );
    let short = EXAMPLE.replace(
        "\"ay_mps2\": 0, \"length_m\": 5.21, \"width_m\": 2.04 } ]",
        "\"ay_mps2\": 0, \"predicted\": [[44, 2], [48, 2]] } ]",
    );
    let scene: Scene = serde_json::from_str(&short).unwrap();
    let err = scene.validate().unwrap_err().to_string();
    assert_eq!(
        err,
        "others[0].predicted has 2 points, expected 25 (horizon_s / step_s)"
    );
}

#[test]
fn risk_config_reads_partial_toml_and_rejects_unknown_fields() {
    let c: trajrisk_risk::RiskConfig = toml::from_str("sigma_lateral_m = 2.0\n").unwrap();
    assert_eq!(c.sigma_lateral_m, 2.0);
    assert_eq!(c.weight_ttc, 0.6);
    assert!(toml::from_str::<trajrisk_risk::RiskConfig>("sigma = 2.0\n").is_err());
}
