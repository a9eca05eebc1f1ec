//! The decision over manoeuvre modes, on scenes whose right answer follows from kinematics:
//! three lanes at y = 2 / 6 / 10 m, the ego in the middle lane at 30 m/s, every box
//! 5.21 x 2.04 m (bumper gap = centre gap - 5.21 m), predictions every 0.2 s over 5 s.

use trajrisk_core::VehicleState;
use trajrisk_core::scene::{Scene, SceneEgo, SceneMode, SceneVehicle};
use trajrisk_risk::{Assessment, Lateral, RiskConfig, assess, assess_uncertain};

const DT_S: f64 = 0.2;
const STEPS: usize = 25;

fn ego() -> SceneEgo {
    SceneEgo {
        state: VehicleState {
            y_m: 6.0,
            vx_mps: 30.0,
            ..VehicleState::default()
        },
        length_m: Some(5.21),
        width_m: Some(2.04),
    }
}

fn vehicle(id: u64, slot: &str, x_m: f64, y_m: f64, vx_mps: f64) -> SceneVehicle {
    SceneVehicle {
        id,
        state: VehicleState {
            x_m,
            y_m,
            vx_mps,
            ..VehicleState::default()
        },
        length_m: Some(5.21),
        width_m: Some(2.04),
        slot: Some(slot.to_owned()),
        predicted: None,
        modes: None,
    }
}

fn path(f: impl Fn(f64) -> [f64; 2]) -> Vec<[f64; 2]> {
    (1..=STEPS).map(|k| f(k as f64 * DT_S)).collect()
}

fn mode(probability: f64, predicted: Vec<[f64; 2]>) -> SceneMode {
    SceneMode {
        probability,
        predicted,
        covariance: None,
    }
}

fn scene(others: Vec<SceneVehicle>) -> Scene {
    let s = Scene {
        horizon_s: STEPS as f64 * DT_S,
        step_s: DT_S,
        lanes_y_m: Some(vec![2.0, 6.0, 10.0]),
        ego: ego(),
        others,
    };
    s.validate().unwrap();
    s
}

/// A car 15 m ahead in the left lane at 27 m/s that cuts into the ego's lane over 3 s (a
/// cosine profile from y = 10 to 6 m) with probability `p`, or keeps its lane, and a car
/// alongside in the right lane at the ego's speed. Cutting in, it leaves a 9.79 m bumper gap
/// closing at 3 m/s: at constant speed the boxes touch after about 3.3 s; braking at b keeps
/// the gap 9.79 - 3 t + b t²/2 positive from b = 0.46 m/s².
fn cut_in(p: f64) -> Scene {
    let x = |t: f64| 15.0 + 27.0 * t;
    let cut = path(|t| {
        let s = (t / 3.0).min(1.0);
        [
            x(t),
            10.0 - 4.0 * (1.0 - (std::f64::consts::PI * s).cos()) / 2.0,
        ]
    });
    let keep = path(|t| [x(t), 10.0]);
    let mut car = vehicle(1, "lf", 15.0, 10.0, 27.0);
    car.modes = Some(if p >= 1.0 {
        vec![mode(1.0, cut)]
    } else {
        vec![mode(p, cut), mode(1.0 - p, keep)]
    });
    scene(vec![car, vehicle(3, "ra", 0.0, 2.0, 30.0)])
}

fn keep_at(r: &Assessment, accel: f64) -> &trajrisk_risk::CandidateRisk {
    r.candidates
        .iter()
        .find(|c| c.lateral == Lateral::Keep && (c.accel_mps2 - accel).abs() < 1e-9)
        .unwrap()
}

#[test]
fn a_likely_cut_in_makes_keeping_speed_inadmissible_and_an_unlikely_one_does_not() {
    let config = RiskConfig::default();
    for p in [0.7, 0.3] {
        let r = assess(&cut_in(p), &config).unwrap();
        let c = keep_at(&r, 0.0);
        // Keeping speed touches the car in the cut-in mode only.
        assert!((c.collision_probability - p).abs() < 1e-9, "p {p}: {c:?}");
        assert!(!c.admissible, "p {p}");
        let rec = r.recommended();
        assert!(r.recommendation.admissible, "p {p}: {:?}", r.recommendation);
        assert_eq!(rec.lateral, Lateral::Keep);
        assert!(rec.accel_mps2 <= -0.46, "p {p}: {}", rec.accel_mps2);
        assert!(rec.collision_probability <= 0.01, "p {p}");
    }
    // Under the most probable mode (keeping its lane) nothing touches the ego at constant speed.
    let r = assess(&cut_in(0.005), &config).unwrap();
    let c = keep_at(&r, 0.0);
    assert!((c.collision_probability - 0.005).abs() < 1e-9, "{c:?}");
    assert!(c.admissible, "{:?}", r.recommendation);
    assert_eq!(r.recommended().accel_mps2, 0.0);
    // At p = 0.3 keeping speed is contact-free under the most probable mode: only its
    // probability of contact rules it out.
    let r = assess(&cut_in(0.3), &config).unwrap();
    assert_eq!(keep_at(&r, 0.0).first_contact_s, None);
}

#[test]
fn draws_within_modes_weigh_each_mode_by_its_probability() {
    // The same scenes with a narrow law (5 cm) around each mode and 100 draws per vehicle,
    // spread over the modes by probability: keeping speed touches in about the cut-in's share.
    let config = RiskConfig::default();
    for (p, drawn) in [(0.3, 30usize), (0.005, 1)] {
        let mut s = cut_in(p);
        for m in s.others[0].modes.as_mut().unwrap() {
            m.covariance = Some(vec![vec![0.05, 0.05, 0.0]; STEPS]);
        }
        let mut r = assess(&s, &config).unwrap();
        let u = assess_uncertain(&s, &[], &mut r, &config, 100, 7).unwrap();
        let i = r
            .candidates
            .iter()
            .position(|c| c.lateral == Lateral::Keep && c.accel_mps2 == 0.0)
            .unwrap();
        let pc = u.candidates[i].collision_probability;
        // Every cut-in draw touches (5 cm cannot undo a 4 m lane change), every keeping one
        // misses (1.96 m lateral gap): P is the cut-in's weight exactly, in `drawn` draws.
        assert!((pc - p).abs() < 1e-9, "p {p}: {pc} ({drawn} draws)");
        assert_eq!(r.candidates[i].admissible, p <= 0.01);
    }
}

/// A leader 31 m ahead (25.79 m bumper gap) at the ego's speed that cruises, or with
/// probability `p` brakes at 6 m/s² to a stop at t = 5 s.
fn braking_leader(p: f64) -> Scene {
    let cruise = path(|t| [31.0 + 30.0 * t, 6.0]);
    let brake = path(|t| [31.0 + 30.0 * t - 3.0 * t * t, 6.0]);
    let mut leader = vehicle(1, "ef", 31.0, 6.0, 30.0);
    leader.modes = Some(vec![mode(1.0 - p, cruise), mode(p, brake)]);
    scene(vec![leader])
}

#[test]
fn a_leader_that_may_brake_hard_makes_the_ego_brake_enough_for_that_mode() {
    // Braking at b, the gap to the braking leader is 25.79 + (30 t - 3 t²) - (30 t - b t²/2)
    // = 25.79 - (3 - b/2) t², smallest at t = 5 s: positive from b = 6 - 2 * 25.79 / 25 =
    // 3.937 m/s².
    let threshold = 6.0 - 2.0 * 25.79 / 25.0;
    let config = RiskConfig::default();
    let r = assess(&braking_leader(0.2), &config).unwrap();
    for c in r.candidates.iter().filter(|c| c.lateral == Lateral::Keep) {
        let touches = -c.accel_mps2 < threshold - 0.02;
        let clear = -c.accel_mps2 > threshold + 0.02;
        if touches {
            assert!(c.collision_probability >= 0.2 - 1e-9, "{c:?}");
            assert!(!c.admissible);
        }
        if clear {
            assert!(c.collision_probability < 1e-9, "{c:?}");
        }
    }
    let rec = r.recommended();
    assert!(r.recommendation.admissible, "{:?}", r.recommendation);
    assert!(-rec.accel_mps2 >= threshold, "{}", rec.accel_mps2);
    // At 0.005 the same leader does not make the ego brake: the cruising mode decides.
    let r = assess(&braking_leader(0.005), &config).unwrap();
    assert!(r.recommendation.admissible);
    assert_eq!(r.recommended().lateral, Lateral::Keep);
    assert!(r.recommended().accel_mps2.abs() <= 0.05);
}

#[test]
fn a_vehicle_risk_is_the_probability_weighted_risk_of_its_modes() {
    // Each mode alone as a unimodal scene: the weighted sum of the single-vehicle risks is the
    // vehicle's risk in the mixture (one vehicle, so the union is that vehicle's risk).
    let config = RiskConfig::default();
    let s = cut_in(0.3);
    let mut car = s.others[0].clone();
    let modes = car.modes.take().unwrap();
    let alone = |m: &SceneMode| {
        let mut c = car.clone();
        c.predicted = Some(m.predicted.clone());
        assess(&scene(vec![c]), &config).unwrap()
    };
    let (a, b) = (alone(&modes[0]), alone(&modes[1]));
    let mixture = {
        let mut c = car.clone();
        c.modes = Some(modes.clone());
        assess(&scene(vec![c]), &config).unwrap()
    };
    for (m, map) in mixture.maps.iter().enumerate() {
        for (j, &risk) in map.risk.iter().enumerate() {
            let expected = 0.3 * a.maps[m].risk[j] + 0.7 * b.maps[m].risk[j];
            assert!((risk - expected).abs() < 1e-6, "map {m} sample {j}");
        }
    }
}

#[test]
fn what_a_candidate_meets_under_the_most_probable_paths_is_that_of_those_paths_alone() {
    // Oracle: the unimodal scene whose vehicles follow their most probable paths. Each
    // candidate's vehicles (TTC, contact, minimum distance) and first contact in the mixture
    // must be those, whether the most probable mode comes first or last; a vehicle with one
    // path and one out of every slot take part too.
    let config = RiskConfig::default();
    let mut s = cut_in(0.7);
    let leader = vehicle(4, "ef", 30.0, 6.0, 28.0);
    let mut braking = leader.clone();
    braking.modes = Some(vec![
        mode(0.25, path(|t| [30.0 + 28.0 * t - 2.0 * t * t, 6.0])),
        mode(0.6, path(|t| [30.0 + 28.0 * t, 6.0])),
        mode(0.15, path(|t| [30.0 + 28.0 * t, 6.0 + 0.5 * t])),
    ]);
    let mut far = vehicle(5, "rff", 120.0, 2.0, 25.0);
    far.slot = None;
    far.predicted = Some(path(|t| [120.0 + 25.0 * t, 2.0]));
    s.others.extend([braking, far]);
    s.validate().unwrap();
    let mut paths = s.clone();
    for v in &mut paths.others {
        v.predicted = v.most_probable_path().map(<[_]>::to_vec);
        v.modes = None;
    }
    let (mixture, alone) = (
        assess(&s, &config).unwrap(),
        assess(&paths, &config).unwrap(),
    );
    assert_eq!(mixture.candidates.len(), alone.candidates.len());
    let mut contacts = 0;
    for (a, b) in mixture.candidates.iter().zip(&alone.candidates) {
        assert_eq!(a.vehicles, b.vehicles, "{:?} {}", a.lateral, a.accel_mps2);
        assert_eq!(
            (a.first_contact_s, a.first_contact_id),
            (b.first_contact_s, b.first_contact_id)
        );
        contacts += usize::from(a.first_contact_s.is_some());
    }
    // Both kinds of candidate are there: some touch the car cutting in, some do not.
    assert!(
        contacts > 0 && contacts < mixture.candidates.len(),
        "{contacts}"
    );
}
