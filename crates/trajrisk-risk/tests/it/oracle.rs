//! The engine against eq. 20/21 evaluated exactly, candidate by candidate and sample by sample,
//! on random scenes: every risk within the documented tolerance (1e-6 absolute), every TTC,
//! contact and minimum distance as the direct computation gives it, and the decisions of the
//! fixture scenes unchanged.
//!
//! The reference uses only the public geometry, in f64 with libm `exp`: tracks built per
//! candidate ([`Track::new`]), the TTC search from t0 on every pair ([`time_to_collision`]),
//! the margins ([`margins_obb_obb`]) and the box distance ([`distance_obb_obb`]) at every
//! sample. The vehicles in the union are the engine's (the relevance filter has its own test:
//! a vehicle left out never touches any candidate, checked here too).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use trajrisk_core::VehicleState;
use trajrisk_core::scene::{CONTEXT_SLOTS, Scene, SceneEgo, SceneVehicle};
use trajrisk_risk::candidate::{EgoCandidate, Quintic};
use trajrisk_risk::obb::{distance_obb_obb, margins_obb_obb};
use trajrisk_risk::spline::CubicSpline2;
use trajrisk_risk::track::{OtherMotion, TimeGrid, Track};
use trajrisk_risk::ttc::{TtcParams, time_to_collision};
use trajrisk_risk::{Assessment, NoContactTtc, RiskConfig, assess};

/// The documented accuracy of every risk value (ARCHITECTURE.md, risk engine).
pub const RISK_TOLERANCE: f64 = 1e-6;

/// What the exact computation gives for one candidate.
pub struct Exact {
    /// Risk(t_j) of eq. 21 over the union.
    pub row: Vec<f64>,
    /// Per vehicle in the union: the TTC search from t0, the smallest box distance over
    /// the samples (0 on contact) and the factor 1 - risk_i(t_j) of eq. 21 at every sample.
    pub vehicles: Vec<(u64, Option<f64>, f64, Vec<f64>)>,
}

fn other_track(
    scene: &Scene,
    o: &SceneVehicle,
    config: &RiskConfig,
    grid: &TimeGrid,
) -> Track<OtherMotion> {
    let size = o.size_or(config.default_size);
    let motion = o
        .predicted
        .as_ref()
        .and_then(|pts| {
            let mut knots = vec![[o.state.x_m, o.state.y_m]];
            knots.extend_from_slice(pts);
            CubicSpline2::new(scene.step_s, &knots, [o.state.vx_mps, o.state.vy_mps])
        })
        .map_or(
            OtherMotion::ConstantVelocity {
                position_m: [o.state.x_m, o.state.y_m],
                velocity_mps: [o.state.vx_mps, o.state.vy_mps],
            },
            OtherMotion::Spline,
        );
    Track::new(
        motion,
        size.length_m,
        size.width_m,
        grid,
        config.heading_hold_speed_mps,
    )
}

/// Eq. 20/21 for every candidate `(target_y_m, accel_mps2)` over the vehicles of `scene` in
/// `in_union`, in f64 with libm `exp`; a vehicle outside the union must touch no candidate.
pub fn exact(
    scene: &Scene,
    config: &RiskConfig,
    candidates: &[(f64, f64)],
    in_union: &[u64],
) -> Vec<Exact> {
    let grid = TimeGrid::new(config.time_step_s, scene.horizon_s);
    let params = TtcParams {
        tolerance_s: config.ttc_tolerance_s,
        contact_tolerance_m: config.contact_tolerance_m,
    };
    let others: Vec<(u64, bool, Track<OtherMotion>)> = scene
        .others
        .iter()
        .map(|o| {
            (
                o.id,
                in_union.contains(&o.id),
                other_track(scene, o, config, &grid),
            )
        })
        .collect();
    let inv = |s: f64| 1.0 / (2.0 * s * s);
    let (k1, k2) = (inv(config.sigma_ttc_s), inv(config.sigma_ttce_s));
    let (k3, k4) = (
        inv(config.sigma_longitudinal_m),
        inv(config.sigma_lateral_m),
    );
    let e = &scene.ego;
    let size = e.size_or(config.default_size);
    candidates
        .iter()
        .map(|&(target_y_m, accel_mps2)| {
            let lat = Quintic::new(
                e.state.y_m,
                e.state.vy_mps,
                e.state.ay_mps2,
                target_y_m,
                scene.horizon_s,
            );
            let ego = Track::new(
                EgoCandidate::new(e.state.x_m, e.state.vx_mps, accel_mps2, lat),
                size.length_m,
                size.width_m,
                &grid,
                config.heading_hold_speed_mps,
            );
            let mut keep = vec![1.0f64; grid.len()];
            let mut vehicles = Vec::new();
            for (id, in_union, other) in &others {
                let ttc = time_to_collision(&grid, &ego, other, &params);
                if !in_union {
                    assert!(
                        ttc.is_none(),
                        "vehicle {id} out of reach touches a candidate"
                    );
                    continue;
                }
                let mut min_d = f64::INFINITY;
                let mut factors = Vec::with_capacity(grid.len());
                for (j, k) in keep.iter_mut().enumerate() {
                    let t = grid.time_s(j);
                    let (a, b) = (ego.obb_at_sample(j), other.obb_at_sample(j));
                    min_d = min_d.min(distance_obb_obb(&a, &b));
                    let m = margins_obb_obb(&a, &b);
                    let (x, y) = (m.longitudinal_m, m.lateral_m);
                    let temporal = match (ttc, config.no_contact_ttc) {
                        (Some(tc), _) => Some(tc),
                        (None, NoContactTtc::Horizon) => Some(scene.horizon_s),
                        (None, NoContactTtc::None) => None,
                    }
                    .map_or(0.0, |tc| {
                        config.weight_ttc
                            * (-tc * tc * k1).exp()
                            * (-(t - tc) * (t - tc) * k2).exp()
                    });
                    let spatial = config.weight_mdm * (-(x * x * k3 + y * y * k4)).exp();
                    let factor = 1.0 - (temporal + spatial);
                    *k *= factor;
                    factors.push(factor);
                }
                let min_d = if ttc.is_some() { 0.0 } else { min_d };
                vehicles.push((*id, ttc, min_d, factors));
            }
            Exact {
                row: keep.iter().map(|k| 1.0 - k).collect(),
                vehicles,
            }
        })
        .collect()
}

fn candidates_of(result: &Assessment) -> Vec<(f64, f64)> {
    result
        .candidates
        .iter()
        .map(|c| (c.target_y_m, c.accel_mps2))
        .collect()
}

/// The largest risk difference between the engine and [`exact`]; panics on any difference in
/// a contact, a TTC beyond 1e-9 s or a minimum distance beyond 1e-6 relative.
pub fn compare(scene: &Scene, config: &RiskConfig, result: &Assessment) -> f64 {
    let exact = exact(scene, config, &candidates_of(result), &result.in_union);
    let mut worst = 0.0f64;
    for (k, (c, x)) in result.candidates.iter().zip(&exact).enumerate() {
        let map = &result
            .maps
            .iter()
            .position(|m| m.lateral == c.lateral)
            .unwrap();
        let row = result.maps[*map].row(k % result.accel_mps2.len());
        for (got, want) in row.iter().zip(&x.row) {
            worst = worst.max((got - want).abs());
        }
        assert_eq!(c.vehicles.len(), x.vehicles.len());
        for (v, &(id, ttc, min_d, _)) in c.vehicles.iter().zip(&x.vehicles) {
            assert_eq!(v.id, id);
            let ctx = || {
                format!(
                    "{:?} a_x {} vehicle {id}: {v:?} vs {ttc:?}",
                    c.lateral, c.accel_mps2
                )
            };
            assert_eq!(v.collides, ttc.is_some(), "{}", ctx());
            if let Some(t) = ttc {
                assert!((v.ttc_s - t).abs() <= 1e-9, "{}", ctx());
            }
            assert!(
                (v.min_distance_m - min_d).abs() <= 1e-6 * min_d.max(1e-3),
                "{}: distance {} vs {min_d}",
                ctx(),
                v.min_distance_m
            );
        }
    }
    worst
}

/// A vehicle of a random scene: state at t0, a constant acceleration and a lane change to
/// `target_y` over `lc_s` seconds (cosine profile), predicted every 0.2 s over 5 s.
fn vehicle(
    id: u64,
    (x, y, vx, ax, target_y, lc_s): (f64, f64, f64, f64, f64, f64),
) -> SceneVehicle {
    let predicted = (1..=25)
        .map(|k| {
            let t = 0.2 * k as f64;
            let s = (t / lc_s).min(1.0);
            let lat = y + (target_y - y) * 0.5 * (1.0 - (std::f64::consts::PI * s).cos());
            // Speed clamped at zero: no reversing.
            let tt = if ax < 0.0 { t.min(vx / -ax) } else { t };
            [x + vx * tt + 0.5 * ax * tt * tt, lat]
        })
        .collect();
    SceneVehicle {
        id,
        state: VehicleState {
            x_m: x,
            y_m: y,
            vx_mps: vx,
            vy_mps: 0.0,
            ax_mps2: ax,
            ay_mps2: 0.0,
        },
        length_m: Some(4.0 + (id % 3) as f64),
        width_m: Some(1.8 + 0.1 * (id % 3) as f64),
        slot: id
            .is_multiple_of(2)
            .then(|| CONTEXT_SLOTS[id as usize].to_owned()),
        predicted: Some(predicted),
        modes: None,
    }
}

fn random_scene(ego: (f64, f64, f64, f64), others: &[(f64, f64, f64, f64, f64, f64)]) -> Scene {
    let (vx, y, vy, ay) = ego;
    Scene {
        horizon_s: 5.0,
        step_s: 0.2,
        lanes_y_m: Some(vec![2.0, 6.0, 10.0]),
        ego: SceneEgo {
            state: VehicleState {
                x_m: 0.0,
                y_m: y,
                vx_mps: vx,
                vy_mps: vy,
                ax_mps2: 0.0,
                ay_mps2: ay,
            },
            length_m: Some(5.21),
            width_m: Some(2.04),
        },
        others: others
            .iter()
            .enumerate()
            .map(|(i, &o)| vehicle(i as u64 + 1, o))
            .collect(),
    }
}

fn lane() -> impl Strategy<Value = f64> {
    prop_oneof![Just(2.0), Just(6.0), Just(10.0), 1.0..11.0f64]
}

proptest! {
    #![proptest_config(Config { cases: 24, rng_seed: RngSeed::Fixed(0x0_4AC1E), ..Config::default() })]

    /// Busy random scenes (up to eight vehicles ahead, behind, alongside and cutting in,
    /// braking to a stop, in both no-contact readings): the engine's maps are within
    /// [`RISK_TOLERANCE`] of eq. 20/21 evaluated exactly, its contacts and TTCs are those of the
    /// search from t0 on every pair, its minimum distances those of a scan of every sample.
    #[test]
    fn maps_match_the_exact_computation_on_random_scenes(
        ego_v in prop_oneof![Just(30.0), 0.0..40.0f64],
        ego_y in prop_oneof![Just(6.0), 4.5..7.5f64],
        ego_vy in prop_oneof![Just(0.0), -1.0..1.0f64],
        ego_ay in prop_oneof![Just(0.0), -0.5..0.5f64],
        others in proptest::collection::vec(
            (-80.0..90.0f64, lane(), 0.0..42.0f64, -4.0..2.0f64, lane(), 1.5..5.0f64),
            1..9,
        ),
        literal in proptest::bool::ANY,
    ) {
        let scene = random_scene((ego_v, ego_y, ego_vy, ego_ay), &others);
        let config = RiskConfig {
            accel_step_mps2: 0.5,
            no_contact_ttc: crate::no_contact_reading(literal),
            ..RiskConfig::default()
        };
        let result = assess(&scene, &config).unwrap();
        let worst = compare(&scene, &config, &result);
        prop_assert!(worst <= RISK_TOLERANCE, "largest risk difference {worst}");
    }
}

/// The benchmark scene, every candidate of the default grid.
#[test]
fn the_benchmark_scene_matches_the_exact_computation() {
    let scene = crate::scene12::scene12();
    for literal in [false, true] {
        let config = RiskConfig {
            no_contact_ttc: crate::no_contact_reading(literal),
            ..RiskConfig::default()
        };
        let result = assess(&scene, &config).unwrap();
        let worst = compare(&scene, &config, &result);
        eprintln!("scene12 literal={literal}: largest risk difference {worst:e}");
        assert!(worst <= RISK_TOLERANCE, "largest risk difference {worst}");
    }
}

/// A number in [-1, 1) from `seed` and two indices (a fixed hash; no state).
fn noise(seed: u64, a: usize, b: usize) -> f64 {
    let mut z = seed ^ (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (b as u64) << 32;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

proptest! {
    #![proptest_config(Config { cases: 12, rng_seed: RngSeed::Fixed(0x0_4AC1F), ..Config::default() })]

    /// The uncertainty-aware mode on random scenes with K = 7 draws that drift apart (and one
    /// vehicle without a prediction, evaluated once): its expected maps, peaks of the expected
    /// risk and E[max_t Risk] within [`RISK_TOLERANCE`] of the product over the vehicles of
    /// the exact per-draw factors, its collision probabilities the exact fractions of
    /// touching draws.
    #[test]
    fn expected_maps_match_the_exact_computation_on_random_scenes(
        ego_v in prop_oneof![Just(30.0), 5.0..40.0f64],
        ego_vy in prop_oneof![Just(0.0), -1.0..1.0f64],
        others in proptest::collection::vec(
            (-60.0..70.0f64, lane(), 0.0..42.0f64, -4.0..2.0f64, lane(), 1.5..5.0f64),
            1..6,
        ),
        seed in proptest::num::u64::ANY,
    ) {
        const K: usize = 7;
        let mut scene = random_scene((ego_v, 6.0, ego_vy, 0.0), &others);
        // The last vehicle keeps a constant velocity in every draw.
        if let Some(last) = scene.others.last_mut() {
            last.predicted = None;
        }
        let draws: Vec<Scene> = (0..K)
            .map(|k| {
                let mut s = scene.clone();
                for (i, o) in s.others.iter_mut().enumerate() {
                    let (dvx, dvy) = (3.0 * noise(seed, k, 2 * i), 0.4 * noise(seed, k, 2 * i + 1));
                    if let Some(p) = o.predicted.as_mut() {
                        for (j, q) in p.iter_mut().enumerate() {
                            let t = 0.2 * (j + 1) as f64;
                            q[0] += dvx * t;
                            q[1] += dvy * t;
                        }
                    }
                }
                s
            })
            .collect();
        let config = RiskConfig { accel_step_mps2: 1.0, ..RiskConfig::default() };
        let mean = assess(&scene, &config).unwrap();
        let e = trajrisk_risk::assess_expected(&scene, &draws, &config).unwrap();
        let cands = candidates_of(&mean);
        let base = exact(&scene, &config, &cands, &e.in_union);
        let per_draw: Vec<Vec<Exact>> =
            draws.iter().map(|d| exact(d, &config, &cands, &e.in_union)).collect();
        let drawn: Vec<bool> = scene
            .others
            .iter()
            .filter(|o| e.in_union.contains(&o.id))
            .map(|o| o.predicted.is_some())
            .collect();
        let n_a = mean.accel_mps2.len();
        let mut worst = 0.0f64;
        for (c, cand) in mean.candidates.iter().enumerate() {
            let n = base[c].row.len();
            // Per vehicle: its factor in draw k (the scene's own when it is not drawn).
            let factor = |i: usize, k: usize, j: usize| {
                let x = if drawn[i] { &per_draw[k][c] } else { &base[c] };
                x.vehicles[i].3[j]
            };
            let n_v = drawn.len();
            let row = &e.maps[c / n_a].risk[(c % n_a) * n..(c % n_a + 1) * n];
            let mut peak = 0.0f64;
            for (j, got) in row.iter().enumerate() {
                let keep: f64 = (0..n_v)
                    .map(|i| (0..K).map(|k| factor(i, k, j)).sum::<f64>() / K as f64)
                    .product();
                let want = (1.0 - keep).clamp(0.0, 1.0);
                worst = worst.max((got - want).abs());
                peak = peak.max(want);
            }
            worst = worst.max((e.max_expected_risk[c] - peak).abs());
            let expected_max = (0..K)
                .map(|k| {
                    (0..n)
                        .map(|j| 1.0 - (0..n_v).map(|i| factor(i, k, j)).product::<f64>())
                        .fold(0.0, f64::max)
                })
                .sum::<f64>()
                / K as f64;
            worst = worst.max((e.expected_max_risk[c] - expected_max).abs());
            let mut no_collision = 1.0f64;
            for (i, &d) in drawn.iter().enumerate() {
                let hits = if d {
                    (0..K).filter(|&k| per_draw[k][c].vehicles[i].1.is_some()).count()
                } else {
                    usize::from(base[c].vehicles[i].1.is_some())
                };
                let k = if d { K } else { 1 };
                no_collision *= 1.0 - hits as f64 / k as f64;
            }
            prop_assert_eq!(
                e.collision_probability[c],
                1.0 - no_collision,
                "{:?} a_x {}",
                cand.lateral,
                cand.accel_mps2
            );
        }
        prop_assert!(worst <= RISK_TOLERANCE, "largest risk difference {}", worst);
    }
}
