//! The decision on scenes whose right answer follows from kinematics (fixtures in
//! `testdata/scenes/decision_*.json`, written by `make_decision_scenes.py` there): three lanes
//! at y = 2 / 6 / 10 m, the ego in the middle lane at 30 m/s, every box 5.21 x 2.04 m
//! (bumper gap = centre gap - 5.21 m).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use trajrisk_core::scene::Scene;
use trajrisk_risk::{Assessment, Lateral, RiskConfig, assess};

fn fixture(name: &str) -> Scene {
    let path = format!(
        "{}/../../testdata/scenes/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let scene: Scene = serde_json::from_str(&text).unwrap();
    scene.validate().unwrap();
    scene
}

fn decide(name: &str) -> Assessment {
    assess(&fixture(name), &RiskConfig::default()).unwrap()
}

fn admissible_at(r: &Assessment, lateral: Lateral, accel: impl Fn(f64) -> bool) -> bool {
    r.candidates
        .iter()
        .any(|c| c.lateral == lateral && accel(c.accel_mps2) && c.admissible)
}

#[test]
fn matched_speed_following_keeps_lane_and_speed() {
    // Leader 31 m ahead (25.8 m bumper gap) and follower 60 m behind, all at 30 m/s: at
    // a_x = 0 nothing changes, so nothing touches and the risk stays flat. Accelerating at
    // a closes the leader gap by a t²/2 = 12.5 a m in 5 s (contact from about 2.1 m/s²);
    // braking opens the follower gap (54.8 m) the same way (contact from about 4.4 m/s²).
    // The ten cars 150-285 m ahead at 30 m/s: at +5 m/s² the ego gains 62.5 m, so the five
    // outside the lane-adjacency slots are out of reach.
    let r = decide("decision_following.json");
    let rec = r.recommended();
    assert!(r.recommendation.admissible, "{:?}", r.recommendation);
    assert_eq!(rec.lateral, Lateral::Keep);
    assert!(rec.accel_mps2.abs() <= 0.05, "{}", rec.accel_mps2);
    assert_eq!(r.out_of_reach, [14, 16, 17, 18, 19]);
    assert!(!admissible_at(&r, Lateral::Keep, |a| a >= 2.2));
    assert!(!admissible_at(&r, Lateral::Keep, |a| a <= -4.5));
}

#[test]
fn a_slower_leader_is_followed_by_braking_in_the_lane() {
    // Leader 30 m ahead (24.8 m gap) at 22 m/s: closing at 8 m/s, the gap after braking at b
    // is 24.8 - 8 t + b t²/2, positive over 5 s from b = 1.22 m/s². Both side lanes hold a
    // car alongside at 30 m/s, so a lane change touches it unless the ego drops back.
    let r = decide("decision_slower_leader.json");
    let rec = r.recommended();
    assert!(r.recommendation.admissible, "{:?}", r.recommendation);
    assert_eq!(rec.lateral, Lateral::Keep);
    assert!(
        (-2.0..=-1.2).contains(&rec.accel_mps2),
        "{}",
        rec.accel_mps2
    );
    assert!(!admissible_at(&r, Lateral::Keep, |a| a > -1.2));
}

#[test]
fn a_fast_car_behind_in_the_left_lane_leaves_the_ego_at_its_speed() {
    // Leader 40 m ahead at 28 m/s: the 34.8 m gap shrinks by 10 m in 5 s at a_x = 0. The car
    // 25 m behind in the left lane at 42 m/s passes alongside, 1.96 m away laterally. Keeping
    // lane and speed touches nobody; changing left touches the fast car.
    let r = decide("decision_fast_car_behind.json");
    let rec = r.recommended();
    assert!(r.recommendation.admissible, "{:?}", r.recommendation);
    assert_eq!(rec.lateral, Lateral::Keep);
    assert!(rec.accel_mps2.abs() <= 0.05, "{}", rec.accel_mps2);
    assert!(!admissible_at(&r, Lateral::Left, |a| a.abs() <= 1.0));
}

#[test]
fn with_no_way_out_the_hardest_braking_delays_the_contact_most() {
    // A car at 5 m/s 20 m ahead (14.8 m gap), closing at 25 m/s: contact at 0.59 s at
    // a_x = 0 and at 0.63 s at -5 m/s² (14.8 = 25 t - 2.5 t²); both side lanes hold a car
    // alongside. Every candidate touches; the latest first contact is the hardest braking
    // (within the 1 ms TTC resolution).
    let r = decide("decision_no_way_out.json");
    let rec = r.recommended();
    assert!(!r.recommendation.admissible);
    assert!(r.optional.is_empty());
    assert_eq!(rec.lateral, Lateral::Keep);
    assert!(
        (-5.0..=-4.5).contains(&rec.accel_mps2),
        "{}",
        rec.accel_mps2
    );
    let t = rec.first_contact_s.unwrap();
    assert!((t - 0.632).abs() < 2e-3, "{t}");
    assert!(
        r.recommendation.reason.contains("latest"),
        "{}",
        r.recommendation.reason
    );
}

#[test]
fn a_cut_in_is_answered_by_braking() {
    // A car 15 m ahead in the left lane at 27 m/s moves into the ego's lane over 3 s (9.8 m
    // gap, closing at 3 m/s): braking at b keeps the gap 9.8 - 3 t + b t²/2 > 0 from
    // b = 0.46 m/s², at constant speed it touches at about 3.3 s. The right lane holds a car
    // alongside. Accelerating is never admissible, nor is changing right at constant speed.
    let r = decide("decision_cut_in.json");
    let rec = r.recommended();
    assert!(r.recommendation.admissible, "{:?}", r.recommendation);
    assert_eq!(rec.lateral, Lateral::Keep);
    assert!(
        (-2.0..=-0.4).contains(&rec.accel_mps2),
        "{}",
        rec.accel_mps2
    );
    assert!(!admissible_at(&r, Lateral::Keep, |a| a >= 0.0));
    assert!(!admissible_at(&r, Lateral::Right, |a| a >= -4.0));
    // The optional behaviours are the admissible intervals: braking in the lane among them.
    assert!(r.optional.iter().any(|o| o.lateral == Lateral::Keep
        && o.accel_min_mps2 <= -4.9
        && (-0.6..=-0.4).contains(&o.accel_max_mps2)));
}

#[test]
fn an_ego_overlapping_a_vehicle_at_t0_is_assessed_and_flagged() {
    // The car ahead's centre is 3 m ahead: the 5.21 m boxes overlap at t0.
    let r = decide("decision_overlap.json");
    assert!(!r.recommendation.admissible);
    assert!(r.optional.is_empty());
    assert!(
        r.candidates
            .iter()
            .all(|c| c.first_contact_s == Some(0.0) && !c.admissible)
    );
    assert!(
        r.recommendation.reason.contains("overlaps vehicle 1 at t0"),
        "{}",
        r.recommendation.reason
    );
    assert!(
        r.maps
            .iter()
            .all(|m| m.risk.iter().all(|v| (0.0..=1.0).contains(v)))
    );
}

#[test]
fn the_literal_eq_17_is_reachable_by_configuration() {
    // With TTC = t_f for pairs that never touch, every such pair adds a temporal bump
    // w_TTC exp(-t_f²/(2σ1²)) = 0.03 peaking at t_f: the risk at the horizon rises by more
    // than one bump, at t0 hardly at all.
    let scene = fixture("decision_following.json");
    let none = assess(&scene, &RiskConfig::default()).unwrap();
    let literal = RiskConfig {
        no_contact_ttc: trajrisk_risk::NoContactTtc::Horizon,
        ..RiskConfig::default()
    };
    let horizon = assess(&scene, &literal).unwrap();
    let (a, b) = (none.maps[0].row(50), horizon.maps[0].row(50));
    let bump = 0.6 * (-25.0f64 / (2.0 * 2.04 * 2.04)).exp();
    assert!(b[50] > a[50] + bump, "{} vs {}", b[50], a[50]);
    // At t0 each bump is only w_TTC exp(-t_f²/σ²) = 0.0015.
    assert!(
        b[50] - a[50] > 10.0 * (b[0] - a[0]),
        "{:?}",
        (a[0], b[0], a[50], b[50])
    );
}

proptest! {
    #![proptest_config(Config { cases: 64, rng_seed: RngSeed::Fixed(0x5A7_0009), ..Config::default() })]

    /// Whatever the scene, a candidate with a contact is never recommended while a
    /// contact-free one exists, and the recommendation is admissible exactly then.
    #[test]
    fn a_contact_is_never_recommended_while_a_contact_free_candidate_exists(
        cars in proptest::collection::vec(
            (-60.0..80.0f64, 0usize..3, 0.0..45.0f64, -0.5..0.5f64), 0..6),
        ego_v in 5.0..40.0f64, ego_a in -2.0..2.0f64,
    ) {
        let mut scene = fixture("decision_following.json");
        scene.ego.state.vx_mps = ego_v;
        scene.ego.state.ax_mps2 = ego_a;
        let template = scene.others[0].clone();
        scene.others = cars
            .iter()
            .enumerate()
            .map(|(i, &(x, lane, vx, vy))| {
                let mut v = template.clone();
                (v.id, v.state.x_m, v.state.y_m, v.state.vx_mps, v.state.vy_mps) = (i as u64 + 1, x, [2.0, 6.0, 10.0][lane], vx, vy);
                v.slot = None;
                v
            })
            .collect();
        let config = RiskConfig { accel_step_mps2: 0.5, ..RiskConfig::default() };
        let r = assess(&scene, &config).unwrap();
        let free = r.candidates.iter().any(|c| c.first_contact_s.is_none());
        let rec = r.recommended();
        prop_assert_eq!(r.recommendation.admissible, free);
        prop_assert_eq!(rec.admissible, free);
        if free {
            prop_assert!(rec.first_contact_s.is_none());
        } else {
            let latest = r.candidates.iter().filter_map(|c| c.first_contact_s).fold(0.0, f64::max);
            prop_assert!(rec.first_contact_s.unwrap() >= latest - config.ttc_tolerance_s);
        }
        // Out-of-reach vehicles touch no candidate: a scene with them only gives the same
        // contacts.
        let mut kept = scene.clone();
        kept.others.retain(|v| r.in_union.contains(&v.id));
        let k = assess(&kept, &config).unwrap();
        for (a, b) in r.candidates.iter().zip(&k.candidates) {
            prop_assert_eq!(a.first_contact_s, b.first_contact_s);
        }
    }
}
