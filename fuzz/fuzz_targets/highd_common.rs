//! One highD recording with one of its three files replaced by the fuzz input.

use std::path::Path;

use trajrisk_data::highd::{HighdFiles, read_recording};
use trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES;

pub const RECORDING_META: &[u8] = include_bytes!("../../testdata/highd-tiny/01_recordingMeta.csv");
pub const TRACKS_META: &[u8] = include_bytes!("../../testdata/highd-tiny/01_tracksMeta.csv");
pub const TRACKS: &[u8] = include_bytes!("../../testdata/highd-tiny/01_tracks.csv");

/// Which file the fuzz input replaces.
#[derive(Clone, Copy)]
pub enum Which {
    RecordingMeta,
    TracksMeta,
    Tracks,
}

pub fn run(which: Which, data: &[u8]) {
    let dir = crate::common::scratch().join("highd");
    let pick = |w: Which, fixed: &'static [u8]| -> &[u8] {
        if std::mem::discriminant(&w) == std::mem::discriminant(&which) {
            data
        } else {
            fixed
        }
    };
    let files = HighdFiles {
        recording_meta: crate::common::put(
            &dir,
            "01_recordingMeta.csv",
            Some(pick(Which::RecordingMeta, RECORDING_META)),
        ),
        tracks_meta: crate::common::put(
            &dir,
            "01_tracksMeta.csv",
            Some(pick(Which::TracksMeta, TRACKS_META)),
        ),
        tracks: crate::common::put(&dir, "01_tracks.csv", Some(pick(Which::Tracks, TRACKS))),
    };
    for smoothing in [None, Some(1.0)] {
        match read_recording(&files, smoothing, DEFAULT_MAX_INPUT_BYTES) {
            Ok((rec, _)) => check(&rec),
            Err(e) => {
                let all: Vec<&Path> = files.all().to_vec();
                crate::common::assert_names_file(&e, &all);
            }
        }
    }
}

/// What a reader returns must be usable downstream: finite states, contiguous frames, and the
/// sample builder must not panic on it.
fn check(rec: &trajrisk_core::Recording) {
    for t in &rec.tracks {
        assert_eq!(t.states.len(), t.lane.len());
        for s in &t.states {
            assert!(s.to_array().iter().all(|v| v.is_finite()), "non-finite state");
        }
    }
    let config = trajrisk_data::DataConfig::default();
    let _ = trajrisk_data::prepare::cut_samples(&[rec], &config, &trajrisk_data::prepare::NoProgress);
}
