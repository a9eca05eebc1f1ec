//! Properties of the maps of a busy scene and of random scenes.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use trajrisk_risk::decision::recommend;
use trajrisk_risk::{CandidateRisk, FallbackRanking, Lateral, Longitudinal, RiskConfig, assess};

use crate::analytic::scene_with;
use crate::scene12::scene12;

#[test]
fn busy_scene_has_three_maps_of_101_by_51_in_range() {
    let result = assess(&scene12(), &RiskConfig::default()).unwrap();
    assert_eq!(result.maps.len(), 3);
    assert_eq!(result.time_s.len(), 51);
    assert_eq!(result.accel_mps2.len(), 101);
    // Vehicles 4 (70 m ahead at 31 m/s) and 8 (50 m behind at 26 m/s, right lane) stay out
    // of reach: even at +5 m/s² the ego is 12.5 m behind 4's rear at 5 s, and even at
    // -5 m/s² it stays ahead of 8 (87.5 m against 80 m covered).
    assert_eq!(result.out_of_reach, [4, 8]);
    assert_eq!(result.in_union.len(), 10);
    let laterals: Vec<Lateral> = result.maps.iter().map(|m| m.lateral).collect();
    assert_eq!(laterals, [Lateral::Keep, Lateral::Left, Lateral::Right]);
    for map in &result.maps {
        assert_eq!(map.risk.len(), 101 * 51);
        assert!(map.risk.iter().all(|r| (0.0..=1.0).contains(r)));
    }
    for (k, c) in result.candidates.iter().enumerate() {
        let map = &result.maps[k / 101];
        let row_max = map.row(k % 101).iter().copied().fold(0.0, f64::max);
        assert_eq!(c.max_risk, row_max);
        assert_eq!(c.vehicles.len(), result.in_union.len());
        for v in &c.vehicles {
            assert!(v.ttc_s >= 0.0 && v.ttc_s <= 5.0);
            assert!(v.min_distance_m >= 0.0);
            assert_eq!(v.collides, v.min_distance_m == 0.0 && v.collides);
        }
    }
    // Accelerating hard into the cut-in is riskier than braking.
    let keep = &result.maps[0];
    assert!(
        keep.row(100).iter().copied().fold(0.0, f64::max)
            > keep.row(0).iter().copied().fold(0.0, f64::max)
    );
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let scene = scene12();
    let config = RiskConfig::default();
    let parallel = assess(&scene, &config).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let serial = pool.install(|| assess(&scene, &config).unwrap());
    assert_eq!(parallel, serial);
}

fn cand(
    lateral: Lateral,
    accel_mps2: f64,
    admissible: bool,
    contact: Option<f64>,
) -> CandidateRisk {
    CandidateRisk {
        lateral,
        target_y_m: 0.0,
        accel_mps2,
        longitudinal: Longitudinal::classify(accel_mps2, 0.5),
        max_risk: 0.3,
        risk_rise: 0.0,
        mean_risk: 0.3,
        first_contact_s: contact,
        first_contact_id: contact.map(|_| 9),
        collision_probability: if contact.is_some() { 1.0 } else { 0.0 },
        collision_probability_ahead: 0.0,
        admissible,
        vehicles: Vec::new(),
    }
}

#[test]
fn the_admissible_candidate_that_changes_least_is_recommended() {
    let config = RiskConfig::default();
    let list = [
        cand(Lateral::Left, 0.0, true, None),
        cand(Lateral::Keep, 1.0, true, None),
        cand(Lateral::Keep, -1.0, true, None),
        cand(Lateral::Keep, 0.0, false, None),
    ];
    // Keeping the lane first; equally far from a_now = 0, the lower a_x.
    let r = recommend(&list, 0.0, &config);
    assert_eq!((r.index, r.admissible), (2, true));
    // Nearest the current acceleration.
    assert_eq!(recommend(&list, 0.8, &config).index, 1);
    let list = [
        cand(Lateral::Right, 0.0, true, None),
        cand(Lateral::Left, 0.0, true, None),
    ];
    assert_eq!(recommend(&list, 0.0, &config).index, 1);
}

#[test]
fn a_lane_change_answers_in_the_fallback_for_the_followers_it_cuts_in_front_of() {
    let with = |lateral, accel, p: f64, p_ahead: f64| CandidateRisk {
        collision_probability: p,
        collision_probability_ahead: p_ahead,
        ..cand(lateral, accel, false, None)
    };
    // Nothing admissible. Braking in the lane risks its own follower (P 0.30, of which 0.05 a
    // vehicle ahead); changing left risks only the follower in the left lane (P 0.20, nothing
    // ahead); keeping speed risks the leader (P 0.6, outside the pool of the lowest P + 0.2).
    let list = [
        with(Lateral::Keep, -2.0, 0.30, 0.05),
        with(Lateral::Left, 0.0, 0.20, 0.0),
        with(Lateral::Keep, 0.0, 0.60, 0.60),
    ];
    let config = RiskConfig::default();
    // The lane change would cut in front of the left lane's follower: its contact is the
    // ego's to answer for, more likely than the 0.05 of braking in the lane.
    let r = recommend(&list, 0.0, &config);
    assert_eq!((r.index, r.admissible), (0, false));
    // Counting only the vehicles ahead, the lane change looks free of blame.
    let ahead = RiskConfig {
        fallback_ranking: FallbackRanking::Ahead,
        ..RiskConfig::default()
    };
    assert_eq!(recommend(&list, 0.0, &ahead).index, 1);
}

#[test]
fn the_fallback_does_not_brake_harder_for_a_difference_the_draws_cannot_tell() {
    let with = |accel, p: f64, p_ahead: f64| CandidateRisk {
        collision_probability: p,
        collision_probability_ahead: p_ahead,
        ..cand(Lateral::Keep, accel, false, None)
    };
    // Nothing admissible, all in the lane. Braking hard never meets the leader in the draws but
    // its follower makes P 0.30; braking mildly meets the leader in one draw of 100 (P ahead
    // 0.01) and has P 0.12; keeping speed is outside the pool (P 0.5 > 0.12 + 0.2).
    let list = [
        with(-4.0, 0.30, 0.0),
        with(-1.0, 0.12, 0.01),
        with(0.0, 0.50, 0.30),
    ];
    // One draw's difference ahead is within what the draws resolve: the lower P decides.
    let r = recommend(&list, 0.0, &RiskConfig::default());
    assert_eq!((r.index, r.admissible), (1, false));
    // Ranked by P(contact ahead) alone, the hard braking wins by that one draw.
    let exact = RiskConfig {
        fallback_answerable_tolerance: 0.0,
        ..RiskConfig::default()
    };
    assert_eq!(recommend(&list, 0.0, &exact).index, 0);
    // Two draws' difference (0.02) is still a tie; a clear one (0.05) is not.
    let list = [with(-4.0, 0.30, 0.0), with(-1.0, 0.12, 0.02)];
    assert_eq!(recommend(&list, 0.0, &RiskConfig::default()).index, 1);
    let list = [with(-4.0, 0.30, 0.0), with(-1.0, 0.12, 0.05)];
    assert_eq!(recommend(&list, 0.0, &RiskConfig::default()).index, 0);
}

#[test]
fn without_an_admissible_candidate_the_latest_contact_is_recommended_and_flagged() {
    let config = RiskConfig::default();
    let list = [
        cand(Lateral::Keep, 0.0, false, Some(1.0)),
        cand(Lateral::Keep, -5.0, false, Some(3.0)),
        cand(Lateral::Left, 0.0, false, Some(2.0)),
    ];
    let r = recommend(&list, 0.0, &config);
    assert_eq!((r.index, r.admissible), (1, false));
    assert!(r.reason.contains("3.00 s"), "{}", r.reason);
    // A contact-free candidate beats every contact, even when its risk rises too much.
    let mut list = list.to_vec();
    list.push(cand(Lateral::Right, 2.0, false, None));
    assert_eq!(recommend(&list, 0.0, &config).index, 3);
    // Overlapping at t0: every contact is at 0, and the reason says so.
    let list = [
        cand(Lateral::Keep, 0.0, false, Some(0.0)),
        cand(Lateral::Keep, -5.0, false, Some(0.0)),
    ];
    let r = recommend(&list, 0.0, &config);
    assert!(
        !r.admissible && r.reason.contains("overlaps vehicle 9 at t0"),
        "{}",
        r.reason
    );
    assert_eq!(r.index, 0);
}

proptest! {
    #![proptest_config(Config { cases: 48, rng_seed: RngSeed::Fixed(0x5A7_0006), ..Config::default() })]

    #[test]
    fn every_risk_is_in_the_unit_interval(
        x in -60.0..60.0f64, y in 0.0..8.0f64, vx in -5.0..45.0f64, vy in -2.0..2.0f64,
        x2 in -60.0..60.0f64, y2 in 0.0..8.0f64, vx2 in 0.0..45.0f64,
        ego_v in 0.0..40.0f64, ego_vy in -1.0..1.0f64,
    ) {
        let others = format!(
            r#"{{ "id": 1, "x_m": {x}, "y_m": {y}, "vx_mps": {vx}, "vy_mps": {vy}, "ax_mps2": 0, "ay_mps2": 0 }},
               {{ "id": 2, "x_m": {x2}, "y_m": {y2}, "vx_mps": {vx2}, "vy_mps": 0, "ax_mps2": 0, "ay_mps2": 0 }}"#
        );
        let mut scene = scene_with(&others);
        scene.ego.state.vx_mps = ego_v;
        scene.ego.state.vy_mps = ego_vy;
        let config = RiskConfig { accel_step_mps2: 1.0, ..RiskConfig::default() };
        let result = assess(&scene, &config).unwrap();
        for map in &result.maps {
            prop_assert!(map.risk.iter().all(|r| (0.0..=1.0).contains(r)));
        }
        for c in &result.candidates {
            for v in &c.vehicles {
                prop_assert!(v.ttc_s >= 0.0 && v.ttc_s <= 5.0);
                prop_assert!(!v.collides || v.min_distance_m == 0.0);
            }
        }
    }
}

/// Eq. 20 and eq. 21 written out directly (f64, libm `exp`, the public geometry), for
/// comparison with the engine's fused, vectorised single-precision evaluation.
#[test]
fn maps_match_the_formula_evaluated_directly() {
    use trajrisk_risk::candidate::{EgoCandidate, Quintic};
    use trajrisk_risk::obb::margins_obb_obb;
    use trajrisk_risk::spline::CubicSpline2;
    use trajrisk_risk::track::{OtherMotion, TimeGrid, Track};
    use trajrisk_risk::ttc::{TtcParams, time_to_collision};

    let scene = scene12();
    let mut checked = 0;
    for literal in [false, true] {
        let config = RiskConfig {
            no_contact_ttc: crate::no_contact_reading(literal),
            ..RiskConfig::default()
        };
        let result = assess(&scene, &config).unwrap();
        let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
        let others: Vec<Track<OtherMotion>> = scene
            .others
            .iter()
            .map(|o| {
                let mut knots = vec![[o.state.x_m, o.state.y_m]];
                knots.extend_from_slice(o.predicted.as_ref().unwrap());
                let s = CubicSpline2::new(scene.step_s, &knots, [o.state.vx_mps, o.state.vy_mps])
                    .unwrap();
                Track::new(OtherMotion::Spline(s), 5.21, 2.04, &grid, 0.5)
            })
            .collect();
        let (s1, s2, s3, s4) = (2.04f64, 2.04f64, 45.0f64, 1.6f64);
        for (m, map) in result.maps.iter().enumerate() {
            for a in [0, 13, 50, 77, 100] {
                let accel = result.accel_mps2[a];
                let ego = &scene.ego;
                let lat = Quintic::new(
                    ego.state.y_m,
                    ego.state.vy_mps,
                    ego.state.ay_mps2,
                    map.target_y_m,
                    5.0,
                );
                let track = Track::new(
                    EgoCandidate::new(ego.state.x_m, ego.state.vx_mps, accel, lat),
                    5.21,
                    2.04,
                    &grid,
                    0.5,
                );
                let ttcs: Vec<Option<f64>> = others
                    .iter()
                    .map(|o| time_to_collision(&grid, &track, o, &TtcParams::default()))
                    .collect();
                // A vehicle left out of the union never touches the candidate.
                for (o, ttc) in scene.others.iter().zip(&ttcs) {
                    if result.out_of_reach.contains(&o.id) {
                        assert!(ttc.is_none() && o.slot.is_none(), "vehicle {}", o.id);
                    }
                }
                for j in 0..grid.len() {
                    let t = grid.time_s(j);
                    let keep: f64 = others
                        .iter()
                        .zip(&ttcs)
                        .zip(&scene.others)
                        .filter(|(_, v)| result.in_union.contains(&v.id))
                        .map(|((o, &ttc), _)| {
                            // No contact: no temporal term, or eq. 17's TTC = t_f read literally.
                            let (w_ttc, ttc) = match ttc {
                                Some(t) => (0.6, t),
                                None if literal => (0.6, 5.0),
                                None => (0.0, 5.0),
                            };
                            let mg = margins_obb_obb(&track.obb_at_sample(j), &o.obb_at_sample(j));
                            let (x, y) = (mg.longitudinal_m, mg.lateral_m);
                            let r = w_ttc
                                * (-ttc * ttc / (2.0 * s1 * s1)).exp()
                                * (-(t - ttc) * (t - ttc) / (2.0 * s2 * s2)).exp()
                                + 0.4
                                    * (-x * x / (2.0 * s3 * s3)).exp()
                                    * (-y * y / (2.0 * s4 * s4)).exp();
                            1.0 - r
                        })
                        .product();
                    let expected = 1.0 - keep;
                    let got = map.at(a, j);
                    // The engine evaluates the per-sample arithmetic in f32.
                    assert!(
                        (got - expected).abs() < 1e-5,
                        "map {m} a {a} t {t}: {got} vs {expected}"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 2 * 3 * 5 * 51);
}

/// The minimum distance of every pair that never touches is the smallest box distance over
/// the grid samples, found by measuring every sample (the engine starts at the smallest margin
/// bound and measures only samples whose bound can still beat it; the lane changes make the
/// boxes non-parallel, where the bound is not the distance).
#[test]
fn min_distances_match_a_scan_of_every_sample() {
    use trajrisk_risk::candidate::{EgoCandidate, Quintic};
    use trajrisk_risk::obb::distance_obb_obb;
    use trajrisk_risk::spline::CubicSpline2;
    use trajrisk_risk::track::{OtherMotion, TimeGrid, Track};

    let scene = scene12();
    let config = RiskConfig::default();
    let result = assess(&scene, &config).unwrap();
    let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
    let others: Vec<(u64, Track<OtherMotion>)> = scene
        .others
        .iter()
        .map(|o| {
            let mut knots = vec![[o.state.x_m, o.state.y_m]];
            knots.extend_from_slice(o.predicted.as_ref().unwrap());
            let s =
                CubicSpline2::new(scene.step_s, &knots, [o.state.vx_mps, o.state.vy_mps]).unwrap();
            (
                o.id,
                Track::new(OtherMotion::Spline(s), 5.21, 2.04, &grid, 0.5),
            )
        })
        .collect();
    let (mut apart, mut tilted) = (0, 0);
    for c in &result.candidates {
        let e = &scene.ego;
        let lat = Quintic::new(
            e.state.y_m,
            e.state.vy_mps,
            e.state.ay_mps2,
            c.target_y_m,
            scene.horizon_s,
        );
        let ego = Track::new(
            EgoCandidate::new(e.state.x_m, e.state.vx_mps, c.accel_mps2, lat),
            5.21,
            2.04,
            &grid,
            0.5,
        );
        for v in c.vehicles.iter().filter(|v| !v.collides) {
            let other = &others.iter().find(|(id, _)| *id == v.id).unwrap().1;
            let scan = (0..grid.len())
                .map(|j| distance_obb_obb(&ego.obb_at_sample(j), &other.obb_at_sample(j)))
                .fold(f64::INFINITY, f64::min);
            assert!(
                (v.min_distance_m - scan).abs() <= 1e-6 * scan.max(1e-3),
                "{:?} a_x {} vehicle {}: {} vs {scan}",
                c.lateral,
                c.accel_mps2,
                v.id,
                v.min_distance_m
            );
            apart += 1;
            tilted += usize::from(c.lateral != trajrisk_risk::Lateral::Keep);
        }
    }
    assert!(
        apart > 1000 && tilted > 500,
        "{apart} pairs apart, {tilted} changing lanes"
    );
}

proptest! {
    #![proptest_config(Config { cases: 40, rng_seed: RngSeed::Fixed(0x5A7_0010), ..Config::default() })]

    /// The engine skips the TTC search for pairs whose margins prove them apart: its contacts
    /// must be exactly those of the search run on every pair.
    #[test]
    fn skipping_the_search_never_changes_a_contact(
        x in -40.0..60.0f64, y in 0.0..8.0f64, vx in 0.0..45.0f64, vy in -1.5..1.5f64,
        ego_v in 0.0..40.0f64, ego_vy in -1.0..1.0f64, ego_ay in -0.5..0.5f64,
    ) {
        use trajrisk_risk::candidate::{EgoCandidate, Quintic};
        use trajrisk_risk::track::{OtherMotion, TimeGrid, Track};
        use trajrisk_risk::ttc::{TtcParams, time_to_collision};
        let others = format!(
            r#"{{ "id": 1, "x_m": {x}, "y_m": {y}, "vx_mps": {vx}, "vy_mps": {vy}, "ax_mps2": 0, "ay_mps2": 0 }}"#
        );
        let mut scene = scene_with(&others);
        scene.ego.state.vx_mps = ego_v;
        scene.ego.state.vy_mps = ego_vy;
        scene.ego.state.ay_mps2 = ego_ay;
        let config = RiskConfig { accel_step_mps2: 0.5, ..RiskConfig::default() };
        let result = assess(&scene, &config).unwrap();
        let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
        let other = Track::new(
            OtherMotion::ConstantVelocity { position_m: [x, y], velocity_mps: [vx, vy] },
            5.21, 2.04, &grid, 0.5,
        );
        for c in &result.candidates {
            let e = &scene.ego;
            let lat = Quintic::new(e.state.y_m, e.state.vy_mps, e.state.ay_mps2, c.target_y_m, scene.horizon_s);
            let ego = Track::new(EgoCandidate::new(e.state.x_m, e.state.vx_mps, c.accel_mps2, lat), 5.21, 2.04, &grid, 0.5);
            let direct = time_to_collision(&grid, &ego, &other, &TtcParams::default());
            let engine = c.vehicles.iter().find(|v| v.id == 1);
            match (direct, engine) {
                (Some(t), Some(v)) => prop_assert!(v.collides && (v.ttc_s - t).abs() < 1e-9, "{t} vs {v:?}"),
                (Some(t), None) => prop_assert!(false, "contact at {t} but vehicle out of reach"),
                (None, Some(v)) => prop_assert!(!v.collides, "{v:?}"),
                (None, None) => {}
            }
        }
    }
}
