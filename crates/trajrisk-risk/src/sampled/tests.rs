use super::*;
use crate::obb::{distance_obb_obb, separation_obb_obb};

/// Rows of a box moving at constant velocity `v` from `p0` with heading `h`.
fn straight(p0: [f64; 2], v: [f64; 2], h: f64, size: [f64; 2], n: usize, dt: f64) -> Vec<f64> {
    (0..n)
        .flat_map(|j| {
            let t = j as f64 * dt;
            [p0[0] + v[0] * t, p0[1] + v[1] * t, h, size[0], size[1]]
        })
        .collect()
}

fn traj(rows: &[f64]) -> SampledTrajectory {
    SampledTrajectory::from_rows(rows, 0.1).unwrap()
}

#[test]
fn rear_end_contact_is_gap_over_closing_speed() {
    // 40 m between centres, 5.21 m cars: bumpers meet when 34.79 m are closed at 10 m/s.
    let ego = traj(&straight(
        [0.0, 2.0],
        [30.0, 0.0],
        0.0,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let lead = traj(&straight(
        [40.0, 2.0],
        [20.0, 0.0],
        0.0,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let c = contact_sampled(&ego, &lead, &TtcParams::default()).unwrap();
    let t = c.ttc_s.unwrap();
    // Touching counts from 1e-6 m (the contact tolerance), 1e-7 s early at 10 m/s.
    assert!((3.479 - 2e-7..=3.479 + 1e-3).contains(&t), "ttc = {t}");
    assert_eq!(c.min_distance_m, 0.0);
}

#[test]
fn contact_at_the_last_sample_counts_and_a_hair_more_misses() {
    let ego = traj(&straight(
        [0.0, 2.0],
        [30.0, 0.0],
        0.0,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let lead = traj(&straight(
        [55.21, 2.0],
        [20.0, 0.0],
        0.0,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let t = contact_sampled(&ego, &lead, &TtcParams::default())
        .unwrap()
        .ttc_s
        .unwrap();
    assert!((t - 5.0).abs() <= 1e-3, "ttc = {t}");
    let lead = traj(&straight(
        [55.22, 2.0],
        [20.0, 0.0],
        0.0,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let c = contact_sampled(&ego, &lead, &TtcParams::default()).unwrap();
    assert_eq!(c.ttc_s, None);
    // Closest at the end: 0.01 m between the bumpers.
    assert!((c.min_distance_m - 0.01).abs() < 1e-9, "{c:?}");
}

#[test]
fn pass_through_between_samples_is_found() {
    // Crossing at 100 m/s along y, heading along y, centre at the ego's at t = 1.05 s:
    // the boxes overlap for about 70 ms, between 0.1 s samples.
    let ego = traj(&straight(
        [0.0, 0.0],
        [0.0, 0.0],
        0.0,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let h = std::f64::consts::FRAC_PI_2;
    let o = traj(&straight(
        [0.0, -105.0],
        [0.0, 100.0],
        h,
        [5.21, 2.04],
        51,
        0.1,
    ));
    let t = contact_sampled(&ego, &o, &TtcParams::default())
        .unwrap()
        .ttc_s
        .unwrap();
    let expected = 1.05 - (5.21 + 2.04) / 2.0 / 100.0;
    assert!(
        t >= expected - 1e-9 && t <= expected + 1e-3,
        "ttc = {t}, expected {expected}"
    );
    for j in 0..ego.len() {
        assert!(separation_obb_obb(&ego.obb_at_sample(j), &o.obb_at_sample(j)) > 0.0);
    }
}

#[test]
fn parallel_lanes_never_touch_and_distance_is_the_lateral_gap() {
    let ego = traj(&straight([0.0, 2.0], [30.0, 0.0], 0.0, [5.0, 2.0], 51, 0.1));
    let o = traj(&straight(
        [-20.0, 6.0],
        [40.0, 0.0],
        0.0,
        [5.0, 2.0],
        51,
        0.1,
    ));
    let c = contact_sampled(&ego, &o, &TtcParams::default()).unwrap();
    assert_eq!(c.ttc_s, None);
    // Side by side at t = 2 s: 4 m between centres, 2 m between the sides.
    assert!((c.min_distance_m - 2.0).abs() < 1e-9, "{c:?}");
}

#[test]
fn a_turning_box_sweeps_into_a_neighbour() {
    // A long box turning about its centre by 90 degrees over 1 s hits a box beside it that
    // it would never touch while it keeps its heading.
    let n = 11;
    let ego: Vec<f64> = (0..n)
        .flat_map(|j| {
            [
                0.0,
                0.0,
                0.5 * std::f64::consts::PI * j as f64 / 10.0,
                10.0,
                1.0,
            ]
        })
        .collect();
    let ego = traj(&ego);
    let o = traj(&straight([0.0, 3.0], [0.0, 0.0], 0.0, [2.0, 2.0], n, 0.1));
    let t = contact_sampled(&ego, &o, &TtcParams::default())
        .unwrap()
        .ttc_s
        .unwrap();
    // Dense reference on the same interpolation.
    let reference = (0..=100_000)
        .map(|k| k as f64 * 1e-5)
        .find(|&t| separation_obb_obb(&ego.obb_at(t), &o.obb_at(t)) <= 1e-6)
        .unwrap();
    assert!(
        t >= reference - 1e-5 && t <= reference + 1e-3 + 1e-9,
        "ttc {t} against {reference}"
    );
}

#[test]
fn heading_takes_the_smaller_rotation_of_the_box() {
    // From heading 0 to heading pi - 0.1 is a turn of -0.1 rad for a symmetric box.
    let rows = [0.0, 0.0, 0.0, 4.0, 2.0, 0.0, 0.0, 3.04159, 4.0, 2.0];
    let t = traj(&rows);
    assert!(
        (t.turn_radps[0] * 0.1 + 0.1).abs() < 1e-4,
        "{}",
        t.turn_radps[0]
    );
    let mid = t.obb_at(0.05);
    assert!((mid.axis[1] + (0.05f64).sin()).abs() < 1e-4, "{mid:?}");
}

#[test]
fn min_distance_equals_the_brute_force_minimum() {
    let ego = traj(&straight(
        [0.0, 2.0],
        [30.0, 0.5],
        0.02,
        [5.0, 2.0],
        51,
        0.1,
    ));
    let o = traj(&straight(
        [30.0, 9.0],
        [22.0, -0.3],
        -0.05,
        [4.5, 1.8],
        51,
        0.1,
    ));
    let c = contact_sampled(&ego, &o, &TtcParams::default()).unwrap();
    assert_eq!(c.ttc_s, None);
    let brute = (0..51)
        .map(|j| distance_obb_obb(&ego.obb_at_sample(j), &o.obb_at_sample(j)))
        .fold(f64::INFINITY, f64::min);
    assert!((c.min_distance_m - brute).abs() < 1e-12, "{c:?} {brute}");
}

#[test]
fn ttc_matches_dense_sampling_on_random_encounters() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5A3_9012);
    let params = TtcParams::default();
    let (mut hits, mut misses) = (0, 0);
    let random_rows = |rng: &mut rand_chacha::ChaCha8Rng, x0: f64, y0: f64| {
        let (vx, vy) = (rng.random_range(0.0..35.0), rng.random_range(-2.0..2.0));
        let (ax, wiggle) = (rng.random_range(-4.0..4.0), rng.random_range(-1.0..1.0));
        let (l, w) = (rng.random_range(3.5..12.0), rng.random_range(1.6..2.6));
        (0..51)
            .flat_map(|j| {
                let t = 0.1 * j as f64;
                let (x, y) = (
                    x0 + vx * t + 0.5 * ax * t * t,
                    y0 + vy * t + wiggle * (1.3 * t).sin(),
                );
                let (dx, dy) = (vx + ax * t, vy + 1.3 * wiggle * (1.3 * t).cos());
                [x, y, dy.atan2(dx.max(0.5)), l, w]
            })
            .collect::<Vec<f64>>()
    };
    for _ in 0..300 {
        let ego = traj(&random_rows(&mut rng, 0.0, 2.0));
        let (x0, y0) = (rng.random_range(-40.0..60.0), rng.random_range(-4.0..8.0));
        let other = traj(&random_rows(&mut rng, x0, y0));
        let ttc = contact_sampled(&ego, &other, &params).unwrap().ttc_s;
        let n = 20_000;
        let reference = (0..=n).map(|k| 5.0 * k as f64 / n as f64).find(|&t| {
            separation_obb_obb(&ego.obb_at(t), &other.obb_at(t)) <= params.contact_tolerance_m
        });
        match (ttc, reference) {
            (Some(t), Some(r)) => {
                hits += 1;
                // First contact c: c <= r <= c + 0.25 ms and c <= t <= c + 1 ms.
                assert!(
                    t >= r - 0.25e-3 - 1e-9 && t <= r + 1e-3 + 1e-9,
                    "{t} vs {r}"
                );
                assert!(separation_obb_obb(&ego.obb_at(t), &other.obb_at(t)) <= 1e-6);
            }
            (None, None) => misses += 1,
            // A graze shorter than the dense step or the tolerance may be seen by one only.
            (Some(t), None) | (None, Some(t)) => {
                let touching = (-4..=4).filter(|k| {
                    let s = t + 0.25e-3 * f64::from(*k);
                    separation_obb_obb(&ego.obb_at(s), &other.obb_at(s)) <= 1e-6
                });
                assert!(touching.count() <= 5, "a long contact missed at {t}");
            }
        }
    }
    assert!(hits > 30 && misses > 30, "{hits} hits, {misses} misses");
}

#[test]
fn bad_rows_are_errors_naming_step_and_field() {
    let mut rows = straight([0.0, 0.0], [1.0, 0.0], 0.0, [4.0, 2.0], 5, 0.1);
    rows[2 * ROW_LEN + 2] = f64::NAN;
    let e = SampledTrajectory::from_rows(&rows, 0.1).unwrap_err();
    assert_eq!(e.to_string(), "step 2: heading_rad is NaN (must be finite)");
    let mut rows = straight([0.0, 0.0], [1.0, 0.0], 0.0, [4.0, 2.0], 5, 0.1);
    rows[3 * ROW_LEN + 4] = 2.5;
    let e = SampledTrajectory::from_rows(&rows, 0.1).unwrap_err();
    assert!(
        matches!(
            e,
            SampledError::SizeChanges {
                step: 3,
                field: "width_m",
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(
        SampledTrajectory::from_rows(&rows[..5], 0.1),
        Err(SampledError::TooFewSteps { steps: 1 })
    ));
    assert!(matches!(
        SampledTrajectory::from_rows(&rows[..7], 0.1),
        Err(SampledError::RowLength { values: 7 })
    ));
    let rows = straight([0.0, 0.0], [1.0, 0.0], 0.0, [0.0, 2.0], 5, 0.1);
    assert!(matches!(
        SampledTrajectory::from_rows(&rows, 0.1),
        Err(SampledError::NonPositiveSize {
            field: "length_m",
            ..
        })
    ));
    assert!(matches!(
        SampledTrajectory::from_rows(&rows, 0.0),
        Err(SampledError::TimeStep { .. })
    ));
    let a = traj(&straight([0.0, 0.0], [1.0, 0.0], 0.0, [4.0, 2.0], 5, 0.1));
    let b = traj(&straight([0.0, 0.0], [1.0, 0.0], 0.0, [4.0, 2.0], 6, 0.1));
    assert!(matches!(
        contacts_sampled(&[a], &[b], &TtcParams::default()),
        Err(SampledError::Mismatch { .. })
    ));
}
