//! The cache written by `prepare` reads back bit for bit, and a second `prepare` replaces it.

use trajrisk_data::cache::SampleCache;
use trajrisk_data::highd;
use trajrisk_data::prepare::{NoProgress, cut_samples};

use crate::{highd_files, prepare_tiny, testdata};

#[test]
fn safetensors_round_trip_is_exact() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    let config = crate::short_protocol();
    prepare_tiny(&out);
    let cache = SampleCache::open(&out).unwrap();

    let files = highd_files(&testdata("highd-tiny"));
    let (rec, _) =
        highd::read_recording(&files, None, trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES).unwrap();
    let built = cut_samples(&[&rec], &config, &NoProgress)
        .unwrap()
        .remove(0)
        .samples;
    assert_eq!(cache.len(), built.len());
    assert_eq!(cache.ov_hist().unwrap(), built.ov_hist.as_slice());
    assert_eq!(cache.sv_hist().unwrap(), built.sv_hist.as_slice());
    assert_eq!(cache.sv_mask().unwrap(), built.sv_mask.as_slice());
    assert_eq!(
        cache.sv_hist_valid().unwrap(),
        built.sv_hist_valid.as_slice()
    );
    assert_eq!(cache.sv_id().unwrap(), built.sv_id.as_slice());
    assert_eq!(cache.fut().unwrap(), built.fut.as_slice());
    assert_eq!(cache.recording().unwrap(), built.recording.as_slice());
    assert_eq!(cache.vehicle_id().unwrap(), built.vehicle_id.as_slice());
    assert_eq!(cache.t0_frame().unwrap(), built.t0_frame.as_slice());
    assert_eq!(cache.split_codes().unwrap(), built.split.as_slice());
    assert_eq!(cache.manoeuvre().unwrap(), Some(built.manoeuvre.as_slice()));
    let m = cache.manifest();
    assert_eq!(m.inputs.len(), 3);
    assert!(m.inputs.iter().all(|f| f.sha256.len() == 64 && f.bytes > 0));
    assert_eq!(m.config, config);

    // Preparing again into the same directory replaces the cache.
    prepare_tiny(&out);
    assert_eq!(SampleCache::open(&out).unwrap().len(), built.len());
}

#[test]
fn a_cache_with_a_wrong_shape_is_rejected() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    prepare_tiny(&out);
    let manifest_path = out.join("manifest.json");
    let text = std::fs::read_to_string(&manifest_path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["history_len"] = serde_json::json!(16);
    std::fs::write(&manifest_path, v.to_string()).unwrap();
    let err = SampleCache::open(&out).unwrap_err().to_string();
    assert!(err.contains("ov_hist") && err.contains("expected"), "{err}");
}
