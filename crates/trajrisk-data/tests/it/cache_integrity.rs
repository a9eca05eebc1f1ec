//! Corrupt caches: a file cut short or changed after it was written, a manifest that disagrees
//! with the files, a cache of another format version, impossible values: each is an error
//! naming the file and what is wrong. And the same inputs give the same bytes.

use std::path::Path;

use trajrisk_data::artefact::FileChecksum;
use trajrisk_data::cache::{MANIFEST_FILE, SAMPLES_FILE, SampleCache};

use crate::{assert_names, prepare_tiny};

fn open_err(dir: &Path) -> String {
    match SampleCache::open(dir) {
        Ok(_) => panic!("a corrupt cache opened"),
        Err(e) => e.to_string(),
    }
}

fn edit_manifest(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join(MANIFEST_FILE);
    let mut m: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    edit(&mut m);
    std::fs::write(&path, serde_json::to_vec_pretty(&m).unwrap()).unwrap();
}

/// Rewrites the samples' record in the manifest to match the file as it is now (a cache
/// whose bytes are intact but that was written by something else).
fn rerecord(dir: &Path) {
    let rec = FileChecksum::of_file(dir, SAMPLES_FILE).unwrap();
    edit_manifest(dir, |m| m["files"] = serde_json::json!([rec]));
}

#[test]
fn a_samples_file_cut_short_or_bit_flipped_is_named() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    prepare_tiny(&out);
    SampleCache::open(&out).unwrap();
    let path = out.join(SAMPLES_FILE);
    let bytes = std::fs::read(&path).unwrap();
    for cut in [bytes.len() - 1, bytes.len() / 2, 9, 0] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        assert_names(
            &open_err(&out),
            &[
                SAMPLES_FILE,
                &format!("{cut} bytes"),
                "cut short",
                MANIFEST_FILE,
            ],
        );
    }
    // One bit anywhere: in the header, in the middle of the data, in the last byte.
    for k in [20, bytes.len() / 2, bytes.len() - 1] {
        let mut flipped = bytes.clone();
        flipped[k] ^= 0x01;
        std::fs::write(&path, &flipped).unwrap();
        assert_names(
            &open_err(&out),
            &[SAMPLES_FILE, "content changed", "xxh3-128"],
        );
    }
}

#[test]
fn a_manifest_that_disagrees_with_the_files_is_named() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    prepare_tiny(&out);
    edit_manifest(&out, |m| {
        m["files"][0]["bytes"] = (m["files"][0]["bytes"].as_u64().unwrap() + 8).into();
    });
    assert_names(&open_err(&out), &[SAMPLES_FILE, "bytes", "recorded"]);

    prepare_tiny(&out);
    edit_manifest(&out, |m| m["files"][0]["xxh3_128"] = "0".repeat(32).into());
    assert_names(&open_err(&out), &[SAMPLES_FILE, "content changed"]);

    prepare_tiny(&out);
    edit_manifest(&out, |m| m["files"] = serde_json::json!([]));
    assert_names(
        &open_err(&out),
        &[
            MANIFEST_FILE,
            "no checksum recorded for `samples.safetensors`",
        ],
    );

    prepare_tiny(&out);
    edit_manifest(&out, |m| {
        m["samples"] = (m["samples"].as_u64().unwrap() + 1).into()
    });
    assert_names(&open_err(&out), &[SAMPLES_FILE, "expected"]);

    prepare_tiny(&out);
    std::fs::write(
        out.join(MANIFEST_FILE),
        b"{\"format\": \"trajrisk-sample-cache\",",
    )
    .unwrap();
    assert_names(
        &open_err(&out),
        &[MANIFEST_FILE, "not a trajrisk manifest", "line 1"],
    );
}

#[test]
fn a_cache_of_another_format_version_says_so() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    prepare_tiny(&out);
    // A version-1 manifest has no `files`: the version is named, not the missing field.
    edit_manifest(&out, |m| {
        m["version"] = 1.into();
        m.as_object_mut().unwrap().remove("files");
    });
    assert_names(
        &open_err(&out),
        &[MANIFEST_FILE, "v1 is not", "run `trajrisk prepare` again"],
    );
    edit_manifest(&out, |m| m["format"] = "something-else".into());
    assert_names(&open_err(&out), &[MANIFEST_FILE, "something-else"]);
}

#[test]
fn impossible_values_are_refused_even_with_a_matching_checksum() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    prepare_tiny(&out);
    let path = out.join(SAMPLES_FILE);
    let mut bytes = std::fs::read(&path).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + header_len]).unwrap();
    let start = 8 + header_len + header["fut"]["data_offsets"][0].as_u64().unwrap() as usize;
    bytes[start..start + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    rerecord(&out);
    assert_names(&open_err(&out), &[SAMPLES_FILE, "`fut`", "not finite"]);

    prepare_tiny(&out);
    let mut bytes = std::fs::read(&path).unwrap();
    let start = 8 + header_len + header["split"]["data_offsets"][0].as_u64().unwrap() as usize;
    bytes[start] = 7;
    std::fs::write(&path, &bytes).unwrap();
    rerecord(&out);
    assert_names(&open_err(&out), &[SAMPLES_FILE, "`split`", "not 0, 1 or 2"]);

    prepare_tiny(&out);
    edit_manifest(&out, |m| m["future_len"] = (1u64 << 40).into());
    assert_names(&open_err(&out), &[MANIFEST_FILE, "`future_len`", "limit"]);
}

#[test]
fn the_same_inputs_give_the_same_bytes() {
    // Two runs of `prepare` in one process still hash their HashMaps with different seeds,
    // which is what used to reorder the `__metadata__` of samples.safetensors.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("cache");
    prepare_tiny(&out);
    let first = (
        std::fs::read(out.join(SAMPLES_FILE)).unwrap(),
        std::fs::read(out.join(MANIFEST_FILE)).unwrap(),
    );
    for _ in 0..4 {
        prepare_tiny(&out);
        assert!(std::fs::read(out.join(SAMPLES_FILE)).unwrap() == first.0);
        assert!(std::fs::read(out.join(MANIFEST_FILE)).unwrap() == first.1);
    }
    // And the header is what Python's safetensors reads: metadata and every tensor.
    let bytes = &first.0;
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&bytes[8..8 + n]).unwrap();
    assert!(
        header.starts_with("{\"__metadata__\":{\"format\":"),
        "{header}"
    );
    assert_eq!(n % 8, 0);
}
