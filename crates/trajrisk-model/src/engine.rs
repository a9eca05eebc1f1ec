//! Batches over threads: a batch is cut into fixed-size shards, each shard runs forward and
//! backward on its own workspace and gradient buffer (rayon), and the shard gradients are
//! summed in shard order. The result is bit-identical whatever the number of threads; the
//! buffers are allocated once, so a training step does not allocate in the steady state.

use rayon::prelude::*;

use crate::config::ModelConfig;
use crate::inputs::{Normalization, SampleArrays};
use crate::model::{CspGanLstm, LossKind, Workspace};
use crate::optim::{Adam, clip_grad_norm};

/// Fewest rows a shard gets when a small inference batch is spread over the shards (below
/// that, handing rows to another thread costs more than it saves).
const MIN_INFERENCE_ROWS: usize = 4;

/// The model with per-shard buffers.
#[derive(Debug)]
pub struct Engine {
    /// The network.
    pub model: CspGanLstm,
    shard_size: usize,
    shards: Vec<Shard>,
    grads: Vec<f32>,
}

#[derive(Debug)]
struct Shard {
    ws: Workspace,
    grads: Vec<f32>,
    loss: f64,
}

/// What one training step reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Mean loss over the batch.
    pub loss: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f32,
}

impl Engine {
    /// An engine for batches of at most `max_batch` samples cut in shards of `shard_size`.
    pub fn new(config: &ModelConfig, max_batch: usize, shard_size: usize) -> Self {
        let model = CspGanLstm::new(config);
        let shard_size = shard_size.clamp(1, max_batch.max(1));
        let n_shards = max_batch.div_ceil(shard_size).max(1);
        let shards = (0..n_shards)
            .map(|_| Shard {
                ws: model.workspace(shard_size),
                grads: vec![0.0; model.num_params()],
                loss: 0.0,
            })
            .collect();
        let grads = vec![0.0; model.num_params()];
        Self {
            model,
            shard_size,
            shards,
            grads,
        }
    }

    /// Maximum batch size.
    pub fn max_batch(&self) -> usize {
        self.shard_size * self.shards.len()
    }

    /// Forward, loss and backward over `indices`, then clipping and one Adam step.
    #[allow(clippy::too_many_arguments)]
    pub fn train_step(
        &mut self,
        params: &mut [f32],
        adam: &mut Adam,
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        loss_kind: LossKind,
        clip_norm: f32,
    ) -> StepReport {
        let total = indices.len();
        let model = &self.model;
        let p: &[f32] = params;
        self.shards
            .par_iter_mut()
            .zip(indices.par_chunks(self.shard_size))
            .for_each(|(shard, idx)| {
                shard.grads.fill(0.0);
                model.forward(p, norm, arrays, idx, &mut shard.ws);
                shard.loss = model.backward(p, &mut shard.grads, loss_kind, total, &mut shard.ws);
            });
        let used = indices.len().div_ceil(self.shard_size);
        // Summed in shard order, so the result does not depend on which thread ran what.
        let loss = self.shards[..used].iter().map(|s| s.loss).sum();
        self.grads.copy_from_slice(&self.shards[0].grads);
        for shard in &self.shards[1..used] {
            for (a, b) in self.grads.iter_mut().zip(&shard.grads) {
                *a += b;
            }
        }
        let grad_norm = clip_grad_norm(&mut self.grads, clip_norm);
        adam.step(params, &self.grads);
        StepReport { loss, grad_norm }
    }

    /// Mean loss over `indices` without gradients, in batches of [`Self::max_batch`].
    pub fn mean_loss(
        &mut self,
        params: &[f32],
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        loss_kind: LossKind,
    ) -> f64 {
        let mut sum = 0.0;
        let max_batch = self.max_batch();
        for batch in indices.chunks(max_batch) {
            let model = &self.model;
            self.shards
                .par_iter_mut()
                .zip(batch.par_chunks(self.shard_size))
                .for_each(|(shard, idx)| {
                    model.forward(params, norm, arrays, idx, &mut shard.ws);
                    shard.loss = model.loss(loss_kind, 1, &mut shard.ws);
                });
            let used = batch.len().div_ceil(self.shard_size);
            sum += self.shards[..used].iter().map(|s| s.loss).sum::<f64>();
        }
        sum / indices.len().max(1) as f64
    }

    /// Runs the inference forward pass ([`CspGanLstm::forward_inference`]) over `indices` (at
    /// most [`Self::max_batch`]) and calls `visit` with each shard's workspace and its sample
    /// indices, in order. The pass decodes each sample's modes at least `min_probability`
    /// probable and its most probable one (0: every mode; see
    /// [`Workspace::decode_modes_above`]).
    pub fn forward_visit(
        &mut self,
        params: &[f32],
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        min_probability: f64,
        mut visit: impl FnMut(&CspGanLstm, &Workspace, &[usize]),
    ) {
        let model = &self.model;
        // A batch smaller than the engine's is spread over all shards (a scene's 12 targets
        // on both threads rather than in one shard of 32); no gradients are summed here, so
        // how rows are grouped only changes which thread computes them.
        let chunk = if indices.len() < self.max_batch() {
            indices
                .len()
                .div_ceil(self.shards.len())
                .clamp(MIN_INFERENCE_ROWS.min(self.shard_size), self.shard_size)
        } else {
            self.shard_size
        };
        self.shards
            .par_iter_mut()
            .zip(indices.par_chunks(chunk))
            .for_each(|(shard, idx)| {
                shard.ws.decode_modes_above(min_probability);
                model.forward_inference(params, norm, arrays, idx, &mut shard.ws);
            });
        for (shard, idx) in self.shards.iter().zip(indices.chunks(chunk)) {
            visit(model, &shard.ws, idx);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optim::AdamConfig;
    use crate::synthetic::OwnedSamples;

    #[test]
    fn shard_results_do_not_depend_on_the_thread_count() {
        let config = ModelConfig::tiny();
        let s = OwnedSamples::highway(10, config.history_len, config.future_len, 1);
        let norm = Normalization::fit(&s.arrays(), &(0..10).collect::<Vec<_>>(), &config);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut engine = Engine::new(&config, 10, 3);
                let mut params = engine.model.init_params(0);
                let mut adam = Adam::new(AdamConfig::default(), params.len());
                let idx: Vec<usize> = (0..10).collect();
                for _ in 0..3 {
                    engine.train_step(
                        &mut params,
                        &mut adam,
                        &norm,
                        &s.arrays(),
                        &idx,
                        LossKind::Nll,
                        10.0,
                    );
                }
                params
            })
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn training_steps_reduce_the_loss() {
        let config = ModelConfig::tiny();
        let s = OwnedSamples::highway(32, config.history_len, config.future_len, 2);
        let idx: Vec<usize> = (0..32).collect();
        let norm = Normalization::fit(&s.arrays(), &idx, &config);
        let mut engine = Engine::new(&config, 32, 16);
        let mut params = engine.model.init_params(0);
        let mut adam = Adam::new(
            AdamConfig {
                lr: 1e-2,
                ..Default::default()
            },
            params.len(),
        );
        let before = engine.mean_loss(&params, &norm, &s.arrays(), &idx, LossKind::Rmse);
        for _ in 0..100 {
            engine.train_step(
                &mut params,
                &mut adam,
                &norm,
                &s.arrays(),
                &idx,
                LossKind::Rmse,
                10.0,
            );
        }
        let after = engine.mean_loss(&params, &norm, &s.arrays(), &idx, LossKind::Rmse);
        assert!(after < 0.5 * before, "RMSE {before} -> {after}");
    }
}
