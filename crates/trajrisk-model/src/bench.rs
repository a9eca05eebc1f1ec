//! The engine's speed on synthetic batches of the paper's shapes: what `trajrisk bench`
//! reports. Timings are medians of repeated steps after warm-up.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::{ModelConfig, TrainConfig};
use crate::engine::Engine;
use crate::inputs::Normalization;
use crate::model::LossKind;
use crate::optim::Adam;
use crate::synthetic::OwnedSamples;

/// The figures `trajrisk bench --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    /// Training throughput (forward, NLL, backward, clipping, Adam) at batch 256.
    pub train_samples_per_s: f64,
    /// Inference latency of one scene of 12 targets, ms.
    pub infer_scene12_ms: f64,
    /// Inference latency of a batch of 256, ms.
    pub infer_batch256_ms: f64,
    /// Threads used.
    pub threads: usize,
}

/// How long to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BenchOptions {
    /// Untimed steps first.
    pub warmup: usize,
    /// Timed steps (the median is reported).
    pub steps: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            warmup: 3,
            steps: 15,
        }
    }
}

fn median_s(mut f: impl FnMut(), opts: BenchOptions) -> f64 {
    for _ in 0..opts.warmup {
        f();
    }
    let mut times: Vec<f64> = (0..opts.steps.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Measures the model of `config` on the current rayon pool (its thread count is reported).
/// Inference splits a batch in one shard per thread; training uses `train.shard_size`.
pub fn run(config: &ModelConfig, train: &TrainConfig, opts: BenchOptions) -> BenchReport {
    let threads = rayon::current_num_threads();
    let batch = train.batch_size;
    let samples = OwnedSamples::highway(batch, config.history_len, config.future_len, 7);
    let arrays = samples.arrays();
    let idx: Vec<usize> = (0..batch).collect();
    let norm = Normalization::fit(&arrays, &idx, config);

    let mut engine = Engine::new(config, batch, train.shard_size);
    let mut params = engine.model.init_params(train.seed);
    let mut adam = Adam::new(train.adam, params.len());
    let step = median_s(
        || {
            engine.train_step(
                &mut params,
                &mut adam,
                &norm,
                &arrays,
                &idx,
                LossKind::Nll,
                train.grad_clip_norm,
            );
        },
        opts,
    );

    let infer = |n: usize| {
        let shard = n.div_ceil(threads).max(1);
        let mut engine = Engine::new(config, n, shard);
        let idx: Vec<usize> = (0..n).collect();
        median_s(
            || engine.forward_visit(&params, &norm, &arrays, &idx, 0.0, |_, _, _| {}),
            BenchOptions {
                warmup: opts.warmup,
                steps: opts.steps * 2,
            },
        )
    };
    let scene12 = infer(12);
    let batch256 = infer(batch.min(256));
    BenchReport {
        train_samples_per_s: batch as f64 / step,
        infer_scene12_ms: scene12 * 1e3,
        infer_batch256_ms: batch256 * 1e3,
        threads,
    }
}
