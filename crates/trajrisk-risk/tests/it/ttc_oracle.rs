//! Continuous TTC against dense sampling on random encounters.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajrisk_risk::candidate::{EgoCandidate, Quintic};
use trajrisk_risk::obb::separation_obb_obb;
use trajrisk_risk::spline::CubicSpline2;
use trajrisk_risk::track::{OtherMotion, TimeGrid, Track};
use trajrisk_risk::ttc::{TtcParams, time_to_collision};

#[test]
fn ttc_matches_dense_sampling_on_random_encounters() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5A7_0007);
    let grid = TimeGrid::new(0.1, 5.0);
    let params = TtcParams::default();
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..300 {
        let lat = Quintic::new(
            rng.random_range(1.0..3.0),
            rng.random_range(-0.5..0.5),
            0.0,
            *[2.0, 6.0].get(rng.random_range(0..2)).unwrap(),
            5.0,
        );
        let ego = EgoCandidate::new(
            0.0,
            rng.random_range(0.0..35.0),
            rng.random_range(-5.0..5.0),
            lat,
        );
        let ego = Track::new(ego, 5.21, 2.04, &grid, 0.5);
        // Another vehicle on a curvy spline through random predictions.
        let (x0, y0) = (rng.random_range(-40.0..60.0), rng.random_range(0.0..8.0));
        let (vx, vy) = (rng.random_range(0.0..35.0), rng.random_range(-1.5..1.5));
        let ax = rng.random_range(-3.0..3.0);
        let mut pts = vec![[x0, y0]];
        for k in 1..=25 {
            let t = 0.2 * k as f64;
            pts.push([
                x0 + vx * t + 0.5 * ax * t * t,
                y0 + vy * t + 0.3 * (1.3 * t).sin(),
            ]);
        }
        let other = OtherMotion::Spline(CubicSpline2::new(0.2, &pts, [vx, vy]).unwrap());
        let other = Track::new(other, rng.random_range(4.0..6.0), 2.0, &grid, 0.5);
        let ttc = time_to_collision(&grid, &ego, &other, &params);
        // Dense reference every 0.25 ms.
        let n = 20_000;
        let reference = (0..=n).map(|k| 5.0 * k as f64 / n as f64).find(|&t| {
            let (a, _) = ego.pose_at(&grid, t);
            let (b, _) = other.pose_at(&grid, t);
            separation_obb_obb(&a, &b) <= params.contact_tolerance_m
        });
        match (ttc, reference) {
            (Some(t), Some(r)) => {
                hits += 1;
                // The first contact c satisfies c <= r <= c + 0.25 ms (dense step) and
                // c <= t <= c + 1 ms (TTC tolerance).
                assert!(
                    t >= r - 0.25e-3 - 1e-9 && t <= r + 1e-3 + 1e-9,
                    "ttc {t} vs dense {r}"
                );
            }
            (None, None) => misses += 1,
            (t, r) => panic!("ttc {t:?} vs dense {r:?}"),
        }
    }
    assert!(hits > 30 && misses > 30, "{hits} hits, {misses} misses");
}
