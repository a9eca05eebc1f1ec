//! Train / val / test assignment.
//!
//! The default time-block split cuts every recording into contiguous blocks of
//! `block_s` seconds, pools the blocks of all input recordings, shuffles them with the seed and
//! deals them out by the configured fractions (at least one block to val and test when there
//! are three or more). A window belongs to the block holding all of its frames; windows crossing
//! a block border are dropped, so no test window shares a frame with a training window.

use std::collections::HashMap;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::config::SplitConfig;

/// A dataset split. The discriminant is the value stored in the cache's `split` tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum Split {
    Train = 0,
    Val = 1,
    Test = 2,
}

impl Split {
    /// All splits in storage order.
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// The split stored as `code`, if valid.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// Block counts per split: at least one block for val and test once there are three blocks.
fn block_counts(n: usize, cfg: &SplitConfig) -> (usize, usize) {
    let test_fraction = (1.0 - cfg.train_fraction - cfg.val_fraction).max(0.0);
    let count = |f: f64| {
        let k = (f * n as f64).round() as usize;
        if f > 0.0 && n >= 3 { k.max(1) } else { k }
    };
    let n_val = count(cfg.val_fraction).min(n);
    let n_test = count(test_fraction).min(n - n_val);
    (n_val, n_test)
}

/// The time-block assignment of a set of recordings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlockSplit {
    blocks: HashMap<(i64, i64), Split>,
}

impl BlockSplit {
    /// Shuffles the blocks of all recordings, given as `(recording_id, number of blocks)`.
    pub fn new(recordings: &[(i64, i64)], cfg: &SplitConfig) -> Self {
        let mut all: Vec<(i64, i64)> = recordings
            .iter()
            .flat_map(|&(rec, n)| (0..n).map(move |b| (rec, b)))
            .collect();
        all.sort_unstable();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
        all.shuffle(&mut rng);
        let (n_val, n_test) = block_counts(all.len(), cfg);
        let n_train = all.len() - n_val - n_test;
        let blocks = all
            .into_iter()
            .enumerate()
            .map(|(i, key)| {
                let split = if i < n_train {
                    Split::Train
                } else if i < n_train + n_val {
                    Split::Val
                } else {
                    Split::Test
                };
                (key, split)
            })
            .collect();
        Self { blocks }
    }

    /// The split of block `block` of recording `recording_id`.
    pub fn get(&self, recording_id: i64, block: i64) -> Option<Split> {
        self.blocks.get(&(recording_id, block)).copied()
    }
}

/// The CS-LSTM reference's split: by vehicle id within a recording, the first
/// `train_fraction` of the id range to train, the next `val_fraction` to val, the rest to test.
pub fn legacy_split(vehicle_id: i64, max_vehicle_id: i64, cfg: &SplitConfig) -> Split {
    let train_max = (cfg.train_fraction * max_vehicle_id as f64).round() as i64;
    let val_max = ((cfg.train_fraction + cfg.val_fraction) * max_vehicle_id as f64).round() as i64;
    if vehicle_id <= train_max {
        Split::Train
    } else if vehicle_id <= val_max {
        Split::Val
    } else {
        Split::Test
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_dealt_by_fraction_and_reproducible() {
        let cfg = SplitConfig::default();
        let recs = [(1, 12), (3, 12), (4, 12), (5, 11)];
        let a = BlockSplit::new(&recs, &cfg);
        let b = BlockSplit::new(&recs, &cfg);
        assert_eq!(a, b);
        let mut counts = HashMap::new();
        for &(r, n) in &recs {
            for blk in 0..n {
                *counts.entry(a.get(r, blk).unwrap()).or_insert(0) += 1;
            }
        }
        assert_eq!(counts[&Split::Val], 5);
        assert_eq!(counts[&Split::Test], 9);
        assert_eq!(counts[&Split::Train], 33);
        let other = BlockSplit::new(
            &recs,
            &SplitConfig {
                seed: 7,
                ..cfg.clone()
            },
        );
        assert_ne!(a, other);
    }

    #[test]
    fn few_blocks_still_give_val_and_test() {
        let cfg = SplitConfig::default();
        let s = BlockSplit::new(&[(1, 5)], &cfg);
        let splits: Vec<Split> = (0..5).map(|b| s.get(1, b).unwrap()).collect();
        assert_eq!(splits.iter().filter(|&&x| x == Split::Val).count(), 1);
        assert_eq!(splits.iter().filter(|&&x| x == Split::Test).count(), 1);
    }

    #[test]
    fn legacy_split_by_id_range() {
        let cfg = SplitConfig::default();
        assert_eq!(legacy_split(70, 100, &cfg), Split::Train);
        assert_eq!(legacy_split(71, 100, &cfg), Split::Val);
        assert_eq!(legacy_split(80, 100, &cfg), Split::Val);
        assert_eq!(legacy_split(81, 100, &cfg), Split::Test);
    }
}
