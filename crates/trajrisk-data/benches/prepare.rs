//! `prepare` of one highD recording: the embedded 5-minute sample by default, or the recording
//! named by `TRAJRISK_BENCH_HIGHD` (e.g. `../shared/data/highd-sim/01_tracks.csv.gz`; the bar
//! is 1 s for that one on 2 cores).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use trajrisk_data::DataConfig;
use trajrisk_data::prepare::{Format, NoProgress, prepare};

fn bench_prepare(c: &mut Criterion) {
    let input = std::env::var_os("TRAJRISK_BENCH_HIGHD").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/highd-sample"),
        PathBuf::from,
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cache");
    let config = DataConfig::default();
    let mut group = c.benchmark_group("prepare");
    group.sample_size(10);
    group.bench_function("highd_recording", |b| {
        b.iter(|| {
            prepare(
                Format::Highd,
                std::slice::from_ref(&input),
                &out,
                &config,
                &NoProgress,
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench_prepare);
criterion_main!(benches);
