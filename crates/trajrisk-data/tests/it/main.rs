//! Integration tests of the data pipeline: readers on the tiny fixtures of `testdata/`, bad
//! input, splits, the cache.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod bad_input;
mod cache_integrity;
mod cache_roundtrip;
mod commonroad;
mod events;
mod full_dataset;
mod manoeuvre_labels;
mod readers;
mod robustness;
mod split_leak;

use std::path::{Path, PathBuf};

use trajrisk_core::{Carriageway, RecordedTrack, Recording};
use trajrisk_data::highd::HighdFiles;
use trajrisk_data::prepare::{Format, NoProgress, prepare};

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

/// The tiny highD fixture (`testdata/highd-tiny`) prepared into `out` with [`short_protocol`].
pub fn prepare_tiny(out: &Path) {
    prepare(
        Format::Highd,
        &[testdata("highd-tiny")],
        out,
        &short_protocol(),
        &NoProgress,
    )
    .unwrap();
}

/// The names of a highD recording's three files (recording 01, as in the fixtures): its
/// metadata, its tracks' metadata and its tracks.
pub const HIGHD_FILES: [&str; 3] = ["01_recordingMeta.csv", "01_tracksMeta.csv", "01_tracks.csv"];

/// The three files of the one highD recording in `dir`, as the reader finds them.
pub fn highd_files(dir: &Path) -> HighdFiles {
    let mut found = trajrisk_data::highd::discover(dir).unwrap();
    assert_eq!(found.len(), 1, "one recording in {}", dir.display());
    found.remove(0)
}

/// A 25 Hz recording `id` of `tracks` on one carriageway (highD direction 2) of two lanes,
/// the left one centred at y = 6 m and the right one at 2 m (markings at 8, 4 and 0 m).
pub fn two_lane_recording(id: i64, tracks: Vec<RecordedTrack>) -> Recording {
    Recording {
        recording_id: id,
        frame_rate_hz: 25.0,
        carriageways: vec![Carriageway {
            direction: 2,
            lane_centres_y_m: vec![6.0, 2.0],
            markings_y_m: vec![8.0, 4.0, 0.0],
        }],
        tracks,
    }
}

/// Asserts that the message `msg` mentions every one of `parts`.
#[track_caller]
pub fn assert_names(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{p}` missing from: {msg}");
    }
}

/// The path in the environment variable `var`, for the `#[ignore]`d checks on full data sets;
/// panics saying that `var` is not set.
#[track_caller]
pub fn env_path(var: &str) -> PathBuf {
    std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("{var} is not set"))
}
