//! Integration tests of trajrisk-model (one binary, per the workspace's habit).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod artefacts;
mod golden;
mod protocol;
mod real_data;

use std::path::PathBuf;

use trajrisk_core::TimeProtocol;
use trajrisk_model::config::{ModelConfig, RunConfig, TrainConfig};
use trajrisk_model::synthetic::OwnedSamples;
use trajrisk_model::train::TrainData;

/// `testdata/<rel>` of the repository.
pub fn testdata(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(rel)
}

/// The tiny network (`ModelConfig::tiny`) with batches of 8, shards of 4 and one epoch per
/// phase.
pub fn tiny_run_config() -> RunConfig {
    RunConfig {
        model: ModelConfig::tiny(),
        train: TrainConfig {
            batch_size: 8,
            shard_size: 4,
            rmse_epochs: 1,
            nll_epochs: 1,
            ..TrainConfig::default()
        },
        data: None,
    }
}

/// 24 highway-like samples from `seed` with the tiny network's history and future lengths,
/// `step_s` apart.
pub fn tiny_samples(step_s: f64, seed: u64) -> OwnedSamples {
    let m = ModelConfig::tiny();
    let p = TimeProtocol {
        step_s,
        history_len: m.history_len,
        future_len: m.future_len,
    };
    OwnedSamples::highway_with(24, p, seed)
}

/// [`tiny_samples`] split for training: the first 16 train, the last 8 validate.
pub fn tiny_train_data(s: &OwnedSamples) -> TrainData<'_> {
    TrainData {
        arrays: s.arrays(),
        train: (0..16).collect(),
        val: (16..24).collect(),
        inputs: None,
    }
}

/// The little-endian `f32` values of a tensor's bytes.
pub fn f32_values(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
