//! The NGSIM reader on one file holding the fuzz input.

use trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES;
use trajrisk_data::ngsim::read_file;

pub fn run(name: &str, data: &[u8]) {
    let dir = crate::common::scratch().join("ngsim");
    let path = crate::common::put(&dir, name, Some(data));
    for smoothing in [None, Some(1.0)] {
        match read_file(&path, 1, smoothing, DEFAULT_MAX_INPUT_BYTES) {
            Ok(recs) => {
                for (rec, _) in &recs {
                    for t in &rec.tracks {
                        assert_eq!(t.states.len(), t.lane.len());
                        for s in &t.states {
                            assert!(s.to_array().iter().all(|v| v.is_finite()), "non-finite state");
                        }
                    }
                }
                let refs: Vec<_> = recs.iter().map(|(r, _)| r).collect();
                let _ = trajrisk_data::prepare::cut_samples(
                    &refs,
                    &trajrisk_data::DataConfig::default(),
                    &trajrisk_data::prepare::NoProgress,
                );
            }
            Err(e) => crate::common::assert_names_file(&e, &[&path]),
        }
    }
}
