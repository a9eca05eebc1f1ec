//! Fuzzes the CommonRoad XML reader (seeds: `testdata/commonroad/`); what it returns must be
//! finite and cut into samples without a panic.
#![no_main]

mod common;

use trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = common::scratch().join("commonroad");
    let path = common::put(&dir, "scenario.xml", Some(data));
    for smoothing in [None, Some(1.0)] {
        match trajrisk_data::commonroad::read_file(&path, 1, smoothing, 0.2, DEFAULT_MAX_INPUT_BYTES) {
            Ok((rec, _)) => {
                for t in &rec.tracks {
                    assert_eq!(t.states.len(), t.lane.len());
                    for s in &t.states {
                        assert!(s.to_array().iter().all(|v| v.is_finite()), "non-finite state");
                    }
                }
                let _ = trajrisk_data::prepare::cut_samples(
                    &[&rec],
                    &trajrisk_data::DataConfig::default(),
                    &trajrisk_data::prepare::NoProgress,
                );
            }
            Err(e) => common::assert_names_file(&e, &[&path]),
        }
    }
});
