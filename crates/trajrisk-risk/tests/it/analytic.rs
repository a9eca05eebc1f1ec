//! Hand-checkable scenes through the whole engine.

use trajrisk_core::scene::Scene;
use trajrisk_risk::{Assessment, CandidateRisk, Lateral, RiskConfig, assess};

/// A scene with the ego at 30 m/s in lane y = 2 and the given other vehicles (JSON objects).
pub fn scene_with(others: &str) -> Scene {
    let text = format!(
        r#"{{ "horizon_s": 5.0, "step_s": 0.2, "lanes_y_m": [2.0, 6.0],
              "ego": {{ "x_m": 0, "y_m": 2, "vx_mps": 30, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0,
                        "length_m": 5.21, "width_m": 2.04 }},
              "others": [{others}] }}"#
    );
    serde_json::from_str(&text).unwrap()
}

pub fn candidate(result: &Assessment, lateral: Lateral, accel_mps2: f64) -> &CandidateRisk {
    result
        .candidates
        .iter()
        .find(|c| c.lateral == lateral && (c.accel_mps2 - accel_mps2).abs() < 1e-9)
        .unwrap()
}

#[test]
fn following_a_slower_car_gives_the_closing_time() {
    // 40 m between centres, 34.79 m between bumpers, closing at 10 m/s.
    let scene = scene_with(
        r#"{ "id": 7, "x_m": 40, "y_m": 2, "vx_mps": 20, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 }"#,
    );
    let result = assess(&scene, &RiskConfig::default()).unwrap();
    let keep = candidate(&result, Lateral::Keep, 0.0);
    let v = keep.vehicles[0];
    assert_eq!(v.id, 7);
    assert!(v.collides);
    assert!((v.ttc_s - 3.479).abs() <= 1e-3, "ttc {}", v.ttc_s);
    assert_eq!(v.min_distance_m, 0.0);
    // Braking hard avoids it within the horizon; accelerating makes it earlier.
    assert!(!candidate(&result, Lateral::Keep, -5.0).vehicles[0].collides);
    assert!(candidate(&result, Lateral::Keep, 2.0).vehicles[0].ttc_s < v.ttc_s);
}

#[test]
fn following_with_predictions_matches_constant_velocity() {
    // The same car given as a spline through its (constant-velocity) predictions.
    let pts: Vec<String> = (1..=25)
        .map(|k| format!("[{}, 2.0]", 40.0 + 20.0 * 0.2 * k as f64))
        .collect();
    let scene = scene_with(&format!(
        r#"{{ "id": 7, "x_m": 40, "y_m": 2, "vx_mps": 20, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0,
              "predicted": [{}] }}"#,
        pts.join(",")
    ));
    let result = assess(&scene, &RiskConfig::default()).unwrap();
    let v = candidate(&result, Lateral::Keep, 0.0).vehicles[0];
    assert!((v.ttc_s - 3.479).abs() <= 1e-3, "ttc {}", v.ttc_s);
}

#[test]
fn a_collision_exactly_at_the_horizon_is_found() {
    // Bumpers 50 m apart, closing at 10 m/s: they meet at exactly t0 + 5 s.
    let scene = scene_with(
        r#"{ "id": 1, "x_m": 55.21, "y_m": 2, "vx_mps": 20, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 }"#,
    );
    let result = assess(&scene, &RiskConfig::default()).unwrap();
    let v = candidate(&result, Lateral::Keep, 0.0).vehicles[0];
    assert!(v.collides, "the contact at t0 + t_f must count");
    assert!((v.ttc_s - 5.0).abs() <= 1e-3);
    assert_eq!(v.min_distance_m, 0.0);
}

#[test]
fn parallel_cars_in_adjacent_lanes_never_collide() {
    let scene = scene_with(
        r#"{ "id": 3, "x_m": -20, "y_m": 6, "vx_mps": 36, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 }"#,
    );
    let config = RiskConfig::default();
    let result = assess(&scene, &config).unwrap();
    for c in result
        .candidates
        .iter()
        .filter(|c| c.lateral == Lateral::Keep)
    {
        let v = c.vehicles[0];
        assert!(!v.collides, "a_x = {}", c.accel_mps2);
        assert_eq!(v.ttc_s, 5.0);
        // Never closer than side by side, and exactly that when the faster car draws level
        // (always when the ego does not accelerate).
        assert!(v.min_distance_m >= 1.96 - 1e-9, "{}", v.min_distance_m);
        if c.accel_mps2 <= 0.0 {
            assert!(
                (v.min_distance_m - 1.96).abs() < 1e-9,
                "{}",
                v.min_distance_m
            );
        }
    }
    // The lateral margin is the lane offset minus the width at every instant.
    use trajrisk_risk::candidate::{EgoCandidate, Quintic};
    use trajrisk_risk::obb::margins_obb_obb;
    use trajrisk_risk::track::{OtherMotion, TimeGrid, Track};
    let grid = TimeGrid::new(0.1, 5.0);
    let lat = Quintic::new(2.0, 0.0, 0.0, 2.0, 5.0);
    let ego = Track::new(
        EgoCandidate::new(0.0, 30.0, 0.0, lat),
        5.21,
        2.04,
        &grid,
        0.5,
    );
    let other = Track::new(
        OtherMotion::ConstantVelocity {
            position_m: [-20.0, 6.0],
            velocity_mps: [36.0, 0.0],
        },
        5.21,
        2.04,
        &grid,
        0.5,
    );
    for j in 0..grid.len() {
        let m = margins_obb_obb(&ego.obb_at_sample(j), &other.obb_at_sample(j));
        assert!((m.lateral_m - 1.96).abs() < 1e-12, "t = {}", grid.time_s(j));
    }
}

#[test]
fn overlapping_at_t0_gives_risk_one_at_t0() {
    // TTC = 0 and both margins 0 at t0, so eq. 20 gives w_ttc * 1 * 1 + w_mdm * 1 * 1 = 0.6 + 0.4
    // at t0 for every candidate, and the union is 1 there; later it decays.
    let scene = scene_with(
        r#"{ "id": 9, "x_m": 2, "y_m": 2.5, "vx_mps": 30, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 }"#,
    );
    let result = assess(&scene, &RiskConfig::default()).unwrap();
    for map in &result.maps {
        for a in 0..result.accel_mps2.len() {
            assert!(
                (map.at(a, 0) - 1.0).abs() < 1e-12,
                "{:?} a {a}: {}",
                map.lateral,
                map.at(a, 0)
            );
        }
    }
    for c in &result.candidates {
        assert_eq!(c.vehicles[0].ttc_s, 0.0);
        assert!(c.vehicles[0].collides);
        assert!((c.max_risk - 1.0).abs() < 1e-12);
    }
}

#[test]
fn no_other_vehicles_recommends_keeping_lane_and_speed() {
    let scene = scene_with("");
    let result = assess(&scene, &RiskConfig::default()).unwrap();
    assert!(result.candidates.iter().all(|c| c.max_risk == 0.0));
    let r = result.recommended();
    assert_eq!((r.lateral, r.accel_mps2), (Lateral::Keep, 0.0));
}

#[test]
fn a_slow_car_ahead_recommends_leaving_or_braking() {
    // Closing at 15 m/s on a 24.79 m bumper gap: keeping the lane needs b >= 15²/(2 x 24.79)
    // = 4.54 m/s²; the left lane is free.
    let scene = scene_with(
        r#"{ "id": 7, "x_m": 30, "y_m": 2, "vx_mps": 15, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 }"#,
    );
    let result = assess(&scene, &RiskConfig::default()).unwrap();
    let r = result.recommended();
    assert!(result.recommendation.admissible && r.admissible);
    assert!(!r.vehicles[0].collides);
    assert!(r.lateral == Lateral::Left || r.accel_mps2 <= -4.5, "{r:?}");
    assert!(candidate(&result, Lateral::Keep, 0.0).vehicles[0].collides);
    assert!(candidate(&result, Lateral::Keep, -4.4).vehicles[0].collides);
    assert!(!candidate(&result, Lateral::Keep, -4.6).vehicles[0].collides);
}
