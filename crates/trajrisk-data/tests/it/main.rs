//! Integration tests of the data pipeline: readers on the tiny fixtures of `testdata/`, bad
//! input, splits, the cache.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod bad_input;
mod cache_integrity;
mod cache_roundtrip;
mod commonroad;
mod commonroad_full;
mod events;
mod full_dataset;
mod manoeuvre_labels;
mod ngsim_full;
mod readers;
mod robustness;
mod split_leak;

use std::path::PathBuf;

/// `testdata/<rel>` of the repository.
pub fn testdata(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(rel)
}

/// A short protocol that the 26-frame fixtures can fill: 0.4 s history, 0.4 s future,
/// 0.2 s steps, t0 every 0.2 s, split by vehicle id.
pub fn short_protocol() -> trajrisk_data::DataConfig {
    use trajrisk_data::config::{DataConfig, SplitConfig, SplitKind};
    DataConfig {
        history_s: 0.4,
        future_s: 0.4,
        stride_s: 0.2,
        split: SplitConfig {
            kind: SplitKind::Legacy,
            ..SplitConfig::default()
        },
        ..DataConfig::default()
    }
}
