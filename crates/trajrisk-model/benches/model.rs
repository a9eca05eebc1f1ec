//! Criterion benchmarks of the full model on synthetic batches of the paper's shapes:
//! a training step at batch 256 and inference of 12 and 256 targets.
//! `trajrisk bench --json` reports the same figures as medians; this is for regressions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use trajrisk_model::config::{ModelConfig, TrainConfig};
use trajrisk_model::engine::Engine;
use trajrisk_model::inputs::Normalization;
use trajrisk_model::model::LossKind;
use trajrisk_model::optim::Adam;
use trajrisk_model::synthetic::OwnedSamples;

fn model_benches(c: &mut Criterion) {
    let config = ModelConfig::default();
    let train = TrainConfig::default();
    let samples = OwnedSamples::highway(256, config.history_len, config.future_len, 7);
    let arrays = samples.arrays();
    let idx: Vec<usize> = (0..256).collect();
    let norm = Normalization::fit(&arrays, &idx, &config);
    let threads = rayon::current_num_threads();

    let mut engine = Engine::new(&config, 256, train.shard_size);
    let mut params = engine.model.init_params(0);
    let mut adam = Adam::new(train.adam, params.len());
    c.bench_function("train_step_batch256", |b| {
        b.iter(|| {
            black_box(engine.train_step(
                &mut params,
                &mut adam,
                &norm,
                &arrays,
                &idx,
                LossKind::Nll,
                10.0,
            ))
        })
    });
    for n in [12usize, 256] {
        let mut engine = Engine::new(&config, n, n.div_ceil(threads));
        let idx: Vec<usize> = (0..n).collect();
        c.bench_function(&format!("infer_batch{n}"), |b| {
            b.iter(|| {
                engine.forward_visit(&params, &norm, &arrays, &idx, 0.0, |_, ws, _| {
                    black_box(ws);
                })
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(3));
    targets = model_benches
}
criterion_main!(benches);
