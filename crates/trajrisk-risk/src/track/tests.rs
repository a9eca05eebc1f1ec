//! Tests of the sampled tracks: the array fill against the scalar sampling kept as its
//! oracle, the grid, the heading hold, the turn-rate bounds.

use super::*;
use proptest::prelude::Just;

/// The scalar sampling this crate used before the array-based fill, kept verbatim as the
/// oracle: samples, single-precision arrays and the largest bounds of `motion` on `grid`.
fn reference<M: Motion>(
    motion: &M,
    radius_m: f64,
    grid: &TimeGrid,
    hold: f64,
) -> (Vec<Sample>, SoaPoses, f64, f64) {
    let mut samples: Vec<Sample> = Vec::new();
    let mut axis = [1.0, 0.0];
    let (mut max_a, mut max_w) = (0.0f64, 0.0f64);
    let mut t_next = 0.0;
    for j in 0..grid.len() {
        let t = t_next;
        t_next = grid.time_s(j + 1);
        let (centre_m, velocity_mps) = motion.kinematics(t);
        let [ax, ay] = if j < grid.n_steps() {
            motion.accel_bounds_mps2(t, grid.time_s(j + 1))
        } else {
            [0.0, 0.0]
        };
        let accel = (ax * ax + ay * ay).sqrt();
        let speed = (velocity_mps[0] * velocity_mps[0] + velocity_mps[1] * velocity_mps[1]).sqrt();
        if speed >= hold && speed > 0.0 {
            axis = [velocity_mps[0] / speed, velocity_mps[1] / speed];
        }
        let (accel, turn) = if j < grid.n_steps() {
            let h = t_next - t;
            let v_min = speed - accel * h;
            let w = if speed + accel * h < hold {
                0.0
            } else if v_min >= hold && v_min > 0.0 {
                let vx = velocity_mps[0].abs() + ax * h;
                let vy = velocity_mps[1].abs() + ay * h;
                (vx * ay + vy * ax) / (v_min * v_min)
            } else {
                f64::INFINITY
            };
            (accel, w)
        } else {
            (0.0, 0.0)
        };
        max_a = max_a.max(accel);
        max_w = max_w.max(turn);
        samples.push(Sample {
            centre_m,
            velocity_mps,
            axis,
            accel_bound_mps2: accel,
            turn_rate_bound_radps: turn,
            accel_bound_ahead_mps2: accel,
            turn_rate_bound_ahead_radps: turn,
        });
    }
    let (mut a, mut w) = (0.0f64, 0.0f64);
    for s in samples.iter_mut().rev() {
        a = a.max(s.accel_bound_mps2);
        w = w.max(s.turn_rate_bound_radps);
        s.accel_bound_ahead_mps2 = a;
        s.turn_rate_bound_ahead_radps = w;
    }
    let origin = samples.first().map_or([0.0, 0.0], |s| s.centre_m);
    let two_r = 2.0 * radius_m;
    let last = samples.len() - 1;
    let slack = |j: usize, s: &Sample| {
        if j < last {
            let h = grid.time_s(j + 1) - grid.time_s(j);
            let turn = (radius_m * s.turn_rate_bound_radps * h).min(two_r);
            (0.5 * s.accel_bound_mps2 * h * h + turn) as f32
        } else {
            0.0
        }
    };
    // Lanes past the last sample repeat it.
    let chunks = (0..samples.len().div_ceil(8))
        .map(|c| {
            let lane = |f: &dyn Fn(usize, &Sample) -> f32| {
                std::array::from_fn(|l| {
                    let j = (8 * c + l).min(last);
                    f(j, &samples[j])
                })
            };
            SoaChunk {
                x_m: lane(&|_, s| (s.centre_m[0] - origin[0]) as f32),
                y_m: lane(&|_, s| (s.centre_m[1] - origin[1]) as f32),
                ux: lane(&|_, s| s.axis[0] as f32),
                uy: lane(&|_, s| s.axis[1] as f32),
                vx_mps: lane(&|_, s| s.velocity_mps[0] as f32),
                vy_mps: lane(&|_, s| s.velocity_mps[1] as f32),
                slack_m: lane(&slack),
            }
        })
        .collect();
    let soa = SoaPoses {
        origin_m: origin,
        chunks,
    };
    (samples, soa, max_a, max_w)
}

/// Bit for bit (NaN-free data): the array-based fill against the scalar reference.
fn assert_same_as_reference<M: Motion + Clone>(track: &Track<M>, grid: &TimeGrid) {
    let (samples, soa, max_a, max_w) =
        reference(&track.motion, track.radius_m, grid, track.hold_speed_mps);
    assert_eq!(track.samples, samples);
    assert_eq!(track.soa, soa);
    assert_eq!(track.max_accel_mps2.to_bits(), max_a.to_bits());
    assert_eq!(track.max_turn_rate_radps.to_bits(), max_w.to_bits());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: 200,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x7AC_F111),
        ..proptest::prelude::ProptestConfig::default()
    })]

    /// Candidates that cruise, brake to a stop (the heading then held), start from rest,
    /// change lanes; splines that stop and turn; on grids whose last step is shorter.
    #[test]
    fn array_fill_matches_the_scalar_reference(
        v0 in proptest::prop_oneof![Just(0.0), 0.0..0.6f64, 0.0..45.0f64],
        a in -8.0..4.0f64,
        y0 in 0.0..10.0f64, vy0 in -1.5..1.5f64, ay0 in -1.0..1.0f64, target in 0.0..10.0f64,
        step in proptest::prop_oneof![Just(0.1), 0.05..0.3f64],
        horizon in proptest::prop_oneof![Just(5.0), 1.0..6.0f64],
        hold in proptest::prop_oneof![Just(0.5), 0.0..2.0f64],
        pts in proptest::collection::vec((-1.0..3.0f64, -0.5..0.5f64), 6..30),
        reused in proptest::bool::ANY,
    ) {
        use crate::candidate::{EgoCandidate, Quintic};
        let g = TimeGrid::new(step, horizon);
        let lat = Quintic::new(y0, vy0, ay0, target, horizon);
        let motion = EgoCandidate::new(3.0, v0, a, lat);
        let ego = if reused {
            // A buffer that held another candidate first (as the map's threads reuse one).
            let other = EgoCandidate::new(0.0, 30.0, 1.0, lat);
            let mut t = Track::new(other, 5.21, 2.04, &g, hold);
            t.reset(motion, &g);
            t
        } else {
            Track::new(motion, 5.21, 2.04, &g, hold)
        };
        assert_same_as_reference(&ego, &g);
        // A spline through a path that stops (increments of 0) and turns.
        let mut p = [1.0, 2.0];
        let knots: Vec<[f64; 2]> = std::iter::once(p)
            .chain(pts.iter().map(|&(dx, dy)| {
                p = [p[0] + dx.max(0.0), p[1] + dy];
                p
            }))
            .collect();
        if let Some(s) = CubicSpline2::new(0.2, &knots, [v0.min(2.0), 0.0]) {
            let span = 0.2 * (knots.len() - 1) as f64;
            let g = TimeGrid::new(step, horizon.min(span));
            assert_same_as_reference(&Track::new(OtherMotion::Spline(s), 4.5, 1.9, &g, hold), &g);
        }
        let cv = OtherMotion::ConstantVelocity { position_m: [5.0, y0], velocity_mps: [v0, vy0 * 0.3] };
        assert_same_as_reference(&Track::new(cv, 4.0, 2.0, &g, hold), &g);
    }
}

#[test]
fn grid_ends_at_the_horizon() {
    let g = TimeGrid::new(0.1, 5.0);
    assert_eq!(g.len(), 51);
    assert_eq!(g.time_s(50), 5.0);
    assert_eq!(g.step_index(5.0), 49);
    assert_eq!(g.last_index_at_or_before(0.35), 3);
    assert_eq!(g.last_index_at_or_before(g.time_s(3)), 3);
    assert_eq!(g.last_index_at_or_before(0.29), 2);
    let g = TimeGrid::new(0.3, 1.0);
    assert_eq!(g.times_s().len(), 5);
    assert_eq!(g.time_s(4), 1.0);
}

#[test]
fn heading_is_held_below_the_hold_speed() {
    let g = TimeGrid::new(0.1, 2.0);
    // Moving diagonally and stopping at t = 1 s: the heading stays diagonal.
    let pts: Vec<[f64; 2]> = (0..=4)
        .map(|k| {
            let t = (0.5 * k as f64).min(1.0);
            [t - 0.5 * t * t, t - 0.5 * t * t]
        })
        .collect();
    let s = CubicSpline2::new(0.5, &pts, [1.0, 1.0]).unwrap();
    let track = Track::new(OtherMotion::Spline(s), 4.0, 2.0, &g, 0.5);
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let last = track.samples.last().unwrap();
    assert!((last.axis[0].abs() - h).abs() < 1e-6 && (last.axis[1].abs() - h).abs() < 1e-6);
    // A standing vehicle points along the road.
    let still = OtherMotion::ConstantVelocity {
        position_m: [0.0, 0.0],
        velocity_mps: [0.0, 0.1],
    };
    let track = Track::new(still, 4.0, 2.0, &g, 0.5);
    assert!(track.samples.iter().all(|s| s.axis == [1.0, 0.0]));
    assert_eq!(track.max_turn_rate_radps, 0.0);
}

fn check_turn_bounds<M: Motion>(track: &Track<M>, grid: &TimeGrid) {
    for j in 0..grid.n_steps() {
        let (t0, t1) = (grid.time_s(j), grid.time_s(j + 1));
        let s = &track.samples[j];
        if !s.turn_rate_bound_radps.is_finite() {
            continue;
        }
        for k in 1..=20 {
            let t = t0 + (t1 - t0) * k as f64 / 20.0;
            let (b, _) = track.pose_at(grid, t);
            let dot = (b.axis[0] * s.axis[0] + b.axis[1] * s.axis[1]).clamp(-1.0, 1.0);
            let angle = dot.acos();
            assert!(
                angle <= s.turn_rate_bound_radps * (t - t0) + 1e-7,
                "sub-step {j}: turned {angle} rad, bound {}",
                s.turn_rate_bound_radps * (t - t0)
            );
        }
    }
}

#[test]
fn turn_rate_bounds_cover_dense_samples() {
    use crate::candidate::{EgoCandidate, Quintic};
    let g = TimeGrid::new(0.1, 5.0);
    for (v0, a) in [(30.0, 0.0), (12.0, -5.0), (3.0, -1.0), (20.0, 3.0)] {
        let lat = Quintic::new(2.0, 0.3, 0.2, 6.0, 5.0);
        let ego = Track::new(EgoCandidate::new(0.0, v0, a, lat), 5.21, 2.04, &g, 0.5);
        check_turn_bounds(&ego, &g);
    }
    let pts: Vec<[f64; 2]> = (0..=25)
        .map(|k| {
            let t = 0.2 * k as f64;
            [8.0 * t - 0.6 * t * t, 2.0 + 1.5 * (0.9 * t).sin()]
        })
        .collect();
    let s = CubicSpline2::new(0.2, &pts, [8.0, 1.35]).unwrap();
    check_turn_bounds(&Track::new(OtherMotion::Spline(s), 4.0, 2.0, &g, 0.5), &g);
    // Straight motion has no turn at all.
    let lat = Quintic::new(2.0, 0.0, 0.0, 2.0, 5.0);
    let ego = Track::new(EgoCandidate::new(0.0, 30.0, -5.0, lat), 5.21, 2.04, &g, 0.5);
    assert_eq!(ego.max_turn_rate_radps, 0.0);
}
