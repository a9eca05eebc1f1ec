//! Speed of the risk engine: one separating-axis test, and the full risk map of a scene with
//! 12 other vehicles (3 lateral behaviours x 101 accelerations, 5 s horizon, TTC to 1 ms).
//!
//! Run with `cargo bench -p trajrisk-risk`; `RAYON_NUM_THREADS=1` gives the one-core figure.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use trajrisk_risk::RiskConfig;
use trajrisk_risk::obb::{Obb, distance_obb_obb, intersects_obb_obb};

mod scene12;

fn boxes() -> Vec<(Obb, Obb)> {
    // A few fixed pairs (overlapping, touching-ish and apart), cycled so that the branch
    // predictor cannot learn one answer.
    (0..64)
        .map(|k| {
            let t = k as f64;
            let a = Obb::new([0.0, 2.0], 0.01 * t.sin(), 5.21, 2.04);
            let b = Obb::new(
                [3.0 * t.cos() * 4.0, 2.0 + 3.0 * (0.7 * t).sin()],
                0.3 * t.cos(),
                5.21,
                2.04,
            );
            (a, b)
        })
        .collect()
}

fn bench_sat(c: &mut Criterion) {
    let pairs = boxes();
    let mut k = 0;
    c.bench_function("sat_obb_pair", |bench| {
        bench.iter(|| {
            k = (k + 1) & 63;
            let (a, b) = &pairs[k];
            intersects_obb_obb(black_box(a), black_box(b))
        })
    });
    c.bench_function("distance_obb_pair", |bench| {
        bench.iter(|| {
            k = (k + 1) & 63;
            let (a, b) = &pairs[k];
            distance_obb_obb(black_box(a), black_box(b))
        })
    });
}

fn bench_map(c: &mut Criterion) {
    let scene = scene12::scene12();
    let config = RiskConfig::default();
    let result = trajrisk_risk::assess(&scene, &config).unwrap();
    assert_eq!(result.maps.len(), 3);
    assert_eq!(result.candidates.len(), 303);
    // Vehicles 4 and 8 are out of every candidate's reach (see tests/it/maps.rs).
    assert_eq!(result.out_of_reach, [4, 8]);
    assert_eq!(result.candidates[0].vehicles.len(), 10);
    c.bench_function("risk_map_12_vehicles", |bench| {
        bench.iter(|| trajrisk_risk::assess(black_box(&scene), black_box(&config)).unwrap())
    });
}

criterion_group!(benches, bench_sat, bench_map);
criterion_main!(benches);
