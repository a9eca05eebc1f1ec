//! Fuzzes opening a sample cache: the input is `manifest.json`, a separator and
//! `samples.safetensors` (seeds: caches prepared from `testdata/`). Whatever opens must be
//! readable in full and score with the baselines without a panic.
#![no_main]

mod common;

use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::{MANIFEST_FILE, SAMPLES_FILE, SampleCache};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let parts = common::split(data, 2);
    let dir = common::scratch().join("cache");
    // Where the manifest is JSON with a `files` list, record the fuzzed samples' true checksum
    // in it, so the parsers behind the check are reached (the check has its own tests).
    let manifest_bytes = parts[0].map(|m| fix_checksum(m, parts[1].unwrap_or_default()));
    let manifest = common::put(&dir, MANIFEST_FILE, manifest_bytes.as_deref());
    let samples = common::put(&dir, SAMPLES_FILE, parts[1]);
    match SampleCache::open(&dir) {
        Ok(cache) => {
            let n = cache.len();
            assert_eq!(cache.split_codes().map(<[u8]>::len).unwrap_or(n), n);
            let _ = cache.ov_hist();
            let _ = cache.sv_hist();
            let _ = cache.sv_mask();
            let _ = cache.sv_hist_valid();
            let _ = cache.sv_id();
            let _ = cache.fut();
            let _ = cache.recording();
            let _ = cache.vehicle_id();
            let _ = cache.t0_frame();
            let _ = cache.indices(None);
            for b in [Baseline::Cv, Baseline::Ca] {
                if let Ok(m) = score(&cache, b, None) {
                    assert!(m.rmse_m.iter().all(|v| v.is_finite() || n == 0));
                }
            }
        }
        Err(e) => common::assert_names_file(&e, &[&manifest, &samples, &dir]),
    }
});

fn fix_checksum(manifest: &[u8], samples: &[u8]) -> Vec<u8> {
    let Ok(mut value) = serde_json::from_slice::<serde_json::Value>(manifest) else {
        return manifest.to_vec();
    };
    if let Some(files) = value.get_mut("files").and_then(|f| f.as_array_mut()) {
        for f in files {
            if f.get("name").and_then(|n| n.as_str()) == Some(SAMPLES_FILE) {
                let record = trajrisk_data::artefact::FileChecksum::of_bytes(SAMPLES_FILE, samples);
                if let Ok(v) = serde_json::to_value(record) {
                    *f = v;
                }
            }
        }
    }
    serde_json::to_vec(&value).unwrap_or_else(|_| manifest.to_vec())
}
