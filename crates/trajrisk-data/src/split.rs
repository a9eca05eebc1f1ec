//! Train / val / test assignment.
//!
//! The default time-block split cuts every recording into contiguous blocks of
//! `block_s` seconds, pools the blocks of all input recordings, shuffles them with the seed and
//! deals them out by the configured fractions (at least one block to val and test when there
//! are three or more). A window belongs to the block holding all of its frames; windows crossing
//! a block border are dropped, so no test window shares a frame with a training window.

use std::collections::{HashMap, HashSet};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::config::SplitConfig;
use crate::error::{DataError, Result};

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

    /// The split of item `i` of a shuffled order whose first `n_train` items train and next
    /// `n_val` validate (the rest test).
    fn at_position(i: usize, n_train: usize, n_val: usize) -> Self {
        if i < n_train {
            Split::Train
        } else if i < n_train + n_val {
            Split::Val
        } else {
            Split::Test
        }
    }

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
            .map(|(i, key)| (key, Split::at_position(i, n_train, n_val)))
            .collect();
        Self { blocks }
    }

    /// The split of block `block` of recording `recording_id`.
    pub fn get(&self, recording_id: i64, block: i64) -> Option<Split> {
        self.blocks.get(&(recording_id, block)).copied()
    }
}

/// The file-group split: the split of each recording, given the names of the files they came
/// from (`None`: left out because it may share vehicles with a validation or test file).
///
/// Files listed together in one of `cfg.groups` may share vehicles. With `test_files` (and
/// optionally `val_files`) named, those files are the test (val) split, every other file that
/// shares a group with one of them is left out, and the rest is training. Without names, the
/// groups joined into connected sets (singletons for unlisted files) are shuffled with the seed
/// and dealt by the fractions, whole sets at a time.
pub fn file_group_splits(names: &[String], cfg: &SplitConfig) -> Result<Vec<Option<Split>>> {
    let known: HashSet<&str> = names.iter().map(String::as_str).collect();
    let config_error = |field: &str, message: String| DataError::Config {
        field: format!("split.{field}"),
        message,
    };
    for (field, list) in [
        ("test_files", &cfg.test_files),
        ("val_files", &cfg.val_files),
    ] {
        for n in list {
            if !known.contains(n.as_str()) {
                return Err(config_error(
                    field,
                    format!(
                        "`{n}` is not among the inputs (names are file names without .gz and .xml: {})",
                        names.join(", ")
                    ),
                ));
            }
        }
    }
    // Which names share a group with which.
    let mut partners: HashMap<&str, HashSet<&str>> = HashMap::new();
    for g in &cfg.groups {
        for a in g {
            for b in g {
                if a != b {
                    partners.entry(a.as_str()).or_default().insert(b.as_str());
                }
            }
        }
    }
    let shares = |a: &str, list: &[String]| {
        list.iter()
            .any(|b| partners.get(a).is_some_and(|p| p.contains(b.as_str())))
    };
    if !cfg.test_files.is_empty() || !cfg.val_files.is_empty() {
        for v in &cfg.val_files {
            if cfg.test_files.contains(v) {
                return Err(config_error(
                    "val_files",
                    format!("`{v}` is also a test file"),
                ));
            }
            if shares(v, &cfg.test_files) {
                return Err(config_error(
                    "val_files",
                    format!("`{v}` shares a group (vehicles) with a test file"),
                ));
            }
        }
        return Ok(names
            .iter()
            .map(|n| {
                if cfg.test_files.contains(n) {
                    Some(Split::Test)
                } else if cfg.val_files.contains(n) {
                    Some(Split::Val)
                } else if shares(n, &cfg.test_files)
                    || (cfg.isolate_val && shares(n, &cfg.val_files))
                {
                    None
                } else {
                    Some(Split::Train)
                }
            })
            .collect());
    }
    // Connected sets of names through the groups; each set is dealt as one block.
    let mut sorted: Vec<&str> = known.iter().copied().collect();
    sorted.sort_unstable();
    let mut set_of: HashMap<&str, i64> = HashMap::new();
    let mut next = 0i64;
    for &start in &sorted {
        if set_of.contains_key(start) {
            continue;
        }
        let mut stack = vec![start];
        while let Some(n) = stack.pop() {
            if set_of.insert(n, next).is_some() {
                continue;
            }
            for p in partners.get(n).into_iter().flatten() {
                if known.contains(p) && !set_of.contains_key(p) {
                    stack.push(p);
                }
            }
        }
        next += 1;
    }
    // Shuffle the sets and deal them; with two sets or more, at least one goes to test (and
    // with three or more, one to validation when its fraction is positive).
    let mut order: Vec<i64> = (0..next).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    order.shuffle(&mut rng);
    let n = order.len();
    let test_fraction = (1.0 - cfg.train_fraction - cfg.val_fraction).max(0.0);
    let mut n_test = (test_fraction * n as f64).round() as usize;
    let mut n_val = (cfg.val_fraction * n as f64).round() as usize;
    if n >= 2 && test_fraction > 0.0 {
        n_test = n_test.max(1);
    }
    if n >= 3 && cfg.val_fraction > 0.0 {
        n_val = n_val.max(1);
    }
    n_test = n_test.min(n);
    n_val = n_val.min(n - n_test);
    let n_train = n - n_test - n_val;
    let split_of_set: HashMap<i64, Split> = order
        .iter()
        .enumerate()
        .map(|(i, &k)| (k, Split::at_position(i, n_train, n_val)))
        .collect();
    Ok(names
        .iter()
        .map(|n| {
            set_of
                .get(n.as_str())
                .and_then(|k| split_of_set.get(k).copied())
        })
        .collect())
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

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn named_test_files_leave_out_their_partners() {
        let cfg = SplitConfig {
            groups: vec![names(&["a", "b"]), names(&["b", "c"]), names(&["d", "e"])],
            test_files: names(&["b"]),
            val_files: names(&["e"]),
            ..SplitConfig::default()
        };
        let s = file_group_splits(&names(&["a", "b", "c", "d", "e", "f"]), &cfg).unwrap();
        assert_eq!(
            s,
            vec![
                None,
                Some(Split::Test),
                None,
                None,
                Some(Split::Val),
                Some(Split::Train)
            ]
        );
    }

    #[test]
    fn a_validation_file_can_keep_its_partners_in_training_but_a_test_file_cannot() {
        let cfg = SplitConfig {
            groups: vec![names(&["a", "b"]), names(&["b", "c"]), names(&["d", "e"])],
            test_files: names(&["b"]),
            val_files: names(&["e"]),
            isolate_val: false,
            ..SplitConfig::default()
        };
        let s = file_group_splits(&names(&["a", "b", "c", "d", "e", "f"]), &cfg).unwrap();
        assert_eq!(
            s,
            vec![
                None,
                Some(Split::Test),
                None,
                Some(Split::Train),
                Some(Split::Val),
                Some(Split::Train)
            ]
        );
    }

    #[test]
    fn unnamed_groups_are_dealt_whole() {
        let cfg = SplitConfig {
            groups: vec![names(&["a", "b"]), names(&["b", "c"])],
            ..SplitConfig::default()
        };
        let all = names(&["a", "b", "c", "d", "e", "f", "g"]);
        let s = file_group_splits(&all, &cfg).unwrap();
        // a, b, c are one connected set: one split for all three.
        assert!(s[0].is_some() && s[0] == s[1] && s[1] == s[2], "{s:?}");
        // 5 sets: at least one each for val and test.
        assert!(
            s.contains(&Some(Split::Val)) && s.contains(&Some(Split::Test)),
            "{s:?}"
        );
        // Two sets: one is test.
        let two = file_group_splits(&names(&["a", "b", "c", "d"]), &cfg).unwrap();
        assert!(
            two.contains(&Some(Split::Test)) && two.contains(&Some(Split::Train)),
            "{two:?}"
        );
        assert_eq!(two[0], two[2]);
    }

    #[test]
    fn bad_file_group_configs_are_refused() {
        let all = names(&["a", "b"]);
        let unknown = SplitConfig {
            test_files: names(&["zz"]),
            ..SplitConfig::default()
        };
        let e = file_group_splits(&all, &unknown).unwrap_err().to_string();
        assert!(e.contains("split.test_files") && e.contains("`zz`"), "{e}");
        let leak = SplitConfig {
            groups: vec![names(&["a", "b"])],
            test_files: names(&["a"]),
            val_files: names(&["b"]),
            ..SplitConfig::default()
        };
        let e = file_group_splits(&all, &leak).unwrap_err().to_string();
        assert!(e.contains("shares a group"), "{e}");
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
