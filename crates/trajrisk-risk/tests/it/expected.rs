//! The uncertainty-aware assessment: it reduces to the mean mode when every draw is the mean,
//! and counts colliding draws.

use trajrisk_risk::{RiskConfig, RiskError, assess, assess_expected};

use crate::scene12::scene12;

#[test]
fn draws_equal_to_the_mean_give_the_mean_mode() {
    let scene = scene12();
    let config = RiskConfig::default();
    let mean = assess(&scene, &config).unwrap();
    for samples in [vec![], vec![scene.clone(); 3]] {
        let e = assess_expected(&scene, &samples, &config).unwrap();
        assert_eq!(e.samples, samples.len());
        assert_eq!(e.maps.len(), mean.maps.len());
        for (a, b) in e.maps.iter().zip(&mean.maps) {
            assert_eq!(a.lateral, b.lateral);
            for (x, y) in a.risk.iter().zip(&b.risk) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
        }
        for (k, c) in mean.candidates.iter().enumerate() {
            let collides = c.vehicles.iter().any(|v| v.collides);
            assert_eq!(e.collision_probability[k], if collides { 1.0 } else { 0.0 });
            assert!((e.expected_max_risk[k] - c.max_risk).abs() < 1e-5);
            assert!((e.max_expected_risk[k] - c.max_risk).abs() < 1e-5);
        }
    }
}

#[test]
fn collision_probability_counts_the_colliding_draws() {
    let mut scene = scene12();
    scene.others.truncate(1);
    scene.lanes_y_m = Some(vec![scene.ego.state.y_m]);
    let config = RiskConfig::default();
    let (ex, ey, v) = (
        scene.ego.state.x_m,
        scene.ego.state.y_m,
        scene.ego.state.vx_mps,
    );
    let n = (scene.horizon_s / scene.step_s).round() as usize;
    let other = &mut scene.others[0];
    (
        other.state.x_m,
        other.state.y_m,
        other.state.vx_mps,
        other.state.vy_mps,
    ) = (ex + 30.0, ey, v, 0.0);
    (other.state.ax_mps2, other.state.ay_mps2) = (0.0, 0.0);
    let draw = |speed: f64| {
        let mut s = scene.clone();
        s.others[0].predicted = Some(
            (1..=n)
                .map(|k| [ex + 30.0 + speed * k as f64 * scene.step_s, ey])
                .collect(),
        );
        s
    };
    let base = draw(v);
    // One draw keeps the ego's speed, the other is 10 m/s slower: the 30 m gap closes within
    // 3 s for an ego keeping its speed, never for one braking at 5 m/s² (closest 20 m).
    let e = assess_expected(&base, &[draw(v), draw(v - 10.0)], &config).unwrap();
    let accels = config.accel_grid_mps2();
    let at = |a: f64| {
        let k = accels.iter().position(|&x| (x - a).abs() < 1e-9).unwrap();
        e.collision_probability[k]
    };
    assert_eq!(at(0.0), 0.5);
    assert_eq!(at(-5.0), 0.0);
    // The mean of the maxima is at least the maximum of the mean (equal here, where one
    // draw's risk is flat).
    for (k, (&em, &me)) in e
        .expected_max_risk
        .iter()
        .zip(&e.max_expected_risk)
        .enumerate()
    {
        assert!(em >= me - 1e-9, "{k}: {em} < {me}");
    }
    // A draw with another ego is refused.
    let mut other_ego = draw(v);
    other_ego.ego.state.vx_mps += 1.0;
    assert_eq!(
        assess_expected(&base, &[other_ego], &config),
        Err(RiskError::Samples)
    );
}

/// One thread (the calling thread runs every block) and the global pool give the same result.
#[test]
fn expected_results_do_not_depend_on_the_thread_count() {
    let scene = scene12();
    let mut draws = vec![scene.clone(); 3];
    for (k, d) in draws.iter_mut().enumerate() {
        for o in &mut d.others {
            for (j, p) in o.predicted.iter_mut().flatten().enumerate() {
                p[0] += 0.05 * (k as f64 - 1.0) * j as f64;
            }
        }
    }
    let config = RiskConfig::default();
    let parallel = assess_expected(&scene, &draws, &config).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let serial = pool.install(|| assess_expected(&scene, &draws, &config).unwrap());
    assert_eq!(parallel, serial);
}

/// The decision alone over the draws (`decide_uncertain`, what the replay keeps) is the one of
/// `assess_uncertain`, probabilities included, bit for bit, although it leaves out the pairs
/// that can no longer change a candidate's probabilities.
#[test]
fn the_decision_alone_is_the_one_of_the_full_uncertain_assessment() {
    use trajrisk_core::scene::SceneVehicle;
    use trajrisk_core::{Gaussian2, Prediction, VehicleState};
    use trajrisk_risk::{assess_uncertain, decide_uncertain};
    let config = RiskConfig::default();
    let check = |scene: &trajrisk_core::scene::Scene| {
        let laws: Vec<Option<Prediction>> = scene
            .others
            .iter()
            .map(|v| {
                let path = v.predicted.as_ref()?;
                let steps = path
                    .iter()
                    .enumerate()
                    .map(|(k, p)| Gaussian2 {
                        mu_x_m: p[0],
                        mu_y_m: p[1],
                        sigma_x_m: 0.4 * (k + 1) as f64,
                        sigma_y_m: 0.15 * (k + 1) as f64,
                        rho: 0.2,
                    })
                    .collect();
                Some(Prediction::gaussian(scene.step_s, steps))
            })
            .collect();
        let mut full = assess(scene, &config).unwrap();
        let u = assess_uncertain(scene, &laws, &mut full, &config, 40, 3).unwrap();
        let mut alone = assess(scene, &config).unwrap();
        decide_uncertain(scene, &laws, &mut alone, &config, 40, 3).unwrap();
        assert_eq!(alone, full);
        let between = u
            .candidates
            .iter()
            .filter(|c| c.collision_probability > 0.0 && c.collision_probability < 1.0)
            .count();
        let certain = full
            .candidates
            .iter()
            .filter(|c| c.collision_probability_ahead == 1.0)
            .count();
        (between, certain)
    };
    let scene = scene12();
    let (between, _) = check(&scene);
    assert!(between > 10, "{between} candidates with 0 < P < 1");
    // A car stopped 120 m ahead in the ego's lane, first of the vehicles: at 30 m/s the ego
    // stops within 115 m only braking at 3.9 m/s² or more, so every candidate that keeps the
    // lane braking less touches it in every draw, and the decision alone leaves out the other
    // vehicles' pairs of those candidates.
    let mut blocked = scene12();
    let ego = blocked.ego;
    let stopped = SceneVehicle {
        id: 999,
        state: VehicleState {
            x_m: ego.state.x_m + 120.0,
            y_m: ego.state.y_m,
            vx_mps: 0.0,
            vy_mps: 0.0,
            ax_mps2: 0.0,
            ay_mps2: 0.0,
        },
        length_m: Some(4.5),
        width_m: Some(1.8),
        slot: None,
        predicted: None,
        modes: None,
    };
    // And a follower without a law, 15 m behind at 33 m/s, second: hard braking meets it in
    // every draw, so P is 1 while P(contact ahead) still depends on the vehicles after it.
    let follower = SceneVehicle {
        id: 998,
        state: VehicleState {
            x_m: ego.state.x_m - 15.0,
            vx_mps: 33.0,
            ..stopped.state
        },
        ..stopped.clone()
    };
    blocked.others.insert(0, stopped);
    blocked.others.insert(1, follower);
    let (between, certain) = check(&blocked);
    assert!(between > 10, "{between} candidates with 0 < P < 1");
    assert!(
        certain > 10,
        "{certain} candidates certain to touch a vehicle ahead"
    );
}
