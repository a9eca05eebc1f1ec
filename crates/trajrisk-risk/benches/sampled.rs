//! Speed of the TTC of sampled trajectories (`trajrisk_risk::sampled`): 300 ego candidates
//! (3 lateral targets x 100 accelerations) against the 12 vehicles of the benchmark scene, 51
//! samples at 0.1 s, from the flat rows to the results (what `trajrisk.ttc` does in Python;
//! the same workload is `crates/trajrisk-py/bench/workloads.py`).
//!
//! Run with `RAYON_NUM_THREADS=1 cargo bench -p trajrisk-risk --bench sampled`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use trajrisk_risk::sampled::{SampledTrajectory, contacts_sampled};
use trajrisk_risk::ttc::TtcParams;

// The benchmark scene's vehicles; its `scene12()` is not used here.
#[allow(dead_code)]
mod scene12;
use scene12::OTHERS;

const STEPS: usize = 51;
const DT_S: f64 = 0.1;
const SIZE_M: [f64; 2] = [5.21, 2.04];

/// Flat rows `[x, y, heading, length, width]` of the 300 candidates and of the 12 others.
fn workload() -> (Vec<f64>, Vec<f64>) {
    let mut egos = Vec::new();
    for target in [6.0, 10.0, 2.0] {
        for k in 0..100 {
            let a = -5.0 + 0.1 * k as f64;
            for j in 0..STEPS {
                let t = j as f64 * DT_S;
                let (x, vx) = (30.0 * t + 0.5 * a * t * t, 30.0 + a * t);
                let s = t / 5.0;
                let y =
                    6.0 + (target - 6.0) * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5));
                let vy =
                    (target - 6.0) * (30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / 5.0;
                egos.extend([x, y, vy.atan2(vx), SIZE_M[0], SIZE_M[1]]);
            }
        }
    }
    let mut others = Vec::new();
    for (x0, y0, vx0, ax, target) in OTHERS {
        for j in 0..STEPS {
            let t = j as f64 * DT_S;
            let (x, vx) = (x0 + vx0 * t + 0.5 * ax * t * t, vx0 + ax * t);
            let s = (t / 3.0).min(1.0);
            let y = y0 + (target - y0) * 0.5 * (1.0 - (PI * s).cos());
            let vy = if t < 3.0 {
                (target - y0) * 0.5 * PI / 3.0 * (PI * s).sin()
            } else {
                0.0
            };
            others.extend([x, y, vy.atan2(vx), SIZE_M[0], SIZE_M[1]]);
        }
    }
    (egos, others)
}

fn run(egos: &[f64], others: &[f64]) -> usize {
    let build = |rows: &[f64]| -> Vec<SampledTrajectory> {
        rows.chunks_exact(STEPS * 5)
            .map(|r| SampledTrajectory::from_rows(r, DT_S).unwrap())
            .collect()
    };
    let (e, o) = (build(egos), build(others));
    let contacts = contacts_sampled(&e, &o, &TtcParams::default()).unwrap();
    contacts.iter().filter(|c| c.ttc_s.is_some()).count()
}

fn bench_sampled(c: &mut Criterion) {
    let (egos, others) = workload();
    assert_eq!(egos.len(), 300 * STEPS * 5);
    assert_eq!(others.len(), 12 * STEPS * 5);
    c.bench_function("ttc_sampled_300x12x51", |bench| {
        bench.iter(|| run(black_box(&egos), black_box(&others)))
    });
}

criterion_group!(benches, bench_sampled);
criterion_main!(benches);
