//! Corrupt artefacts through the binary: every command that opens a cache or a run directory
//! fails with a non-zero exit and a message naming the file and what is wrong, and `train
//! --resume` on a bad checkpoint leaves the run directory as it was. (`bench` reads no file:
//! it times synthetic batches.)

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::{s, sample_cache, testdata, trajrisk};

const CONFIG: &str = "[data]\nhistory_s = 0.6\nfuture_s = 1.0\nstride_s = 10.0\n\
    [data.split]\nkind = \"legacy\"\n\
    [model]\nembedding_size = 4\nencoder_size = 5\ndecoder_size = 6\n\
    dyn_embedding_size = 3\nconv1_depth = 4\nconv2_depth = 3\nattention_size = 4\n\
    history_len = 4\nfuture_len = 5\ntarget = \"cv_residual\"\n\
    [train]\nbatch_size = 16\nshard_size = 8\nrmse_epochs = 1\nnll_epochs = 1\n\
    max_train_samples = 32\nmax_val_samples = 16\n";

/// A cache of the embedded sample and a tiny run trained on it, made once per test process.
fn pristine() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let (dir, _) = sample_cache("artefacts-it", CONFIG);
        let out = trajrisk(&[
            "train",
            "--data",
            s(&dir.join("cache")),
            "--out",
            s(&dir.join("run")),
            "--config",
            s(&dir.join("config.toml")),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn fails_naming(args: &[&str], parts: &[&str]) {
    let out = trajrisk(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "{args:?} succeeded on a corrupt artefact"
    );
    for p in parts {
        assert!(err.contains(p), "{args:?}: `{p}` missing from: {err}");
    }
}

fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_cache_cut_short_is_named_by_every_command_that_opens_it() {
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    copy_dir(&pristine().join("cache"), &cache);
    let samples = cache.join("samples.safetensors");
    let bytes = std::fs::read(&samples).unwrap();
    std::fs::write(&samples, &bytes[..bytes.len() - 4096]).unwrap();
    let what = ["samples.safetensors", "cut short", "manifest.json"];
    fails_naming(&["baseline", "--data", s(&cache), "--model", "cv"], &what);
    let run = pristine().join("run");
    fails_naming(&["eval", "--run", s(&run), "--data", s(&cache)], &what);
    let config = pristine().join("config.toml");
    fails_naming(
        &[
            "train",
            "--data",
            s(&cache),
            "--out",
            s(&d.path().join("r")),
            "--config",
            s(&config),
        ],
        &what,
    );
}

#[test]
fn a_run_whose_weights_changed_is_named_by_eval_and_assess() {
    let d = tempfile::tempdir().unwrap();
    let run = d.path().join("run");
    copy_dir(&pristine().join("run"), &run);
    let weights = run.join("model.safetensors");
    let mut bytes = std::fs::read(&weights).unwrap();
    let k = bytes.len() - 10;
    bytes[k] ^= 0x80;
    std::fs::write(&weights, &bytes).unwrap();
    let what = ["model.safetensors", "content changed"];
    let cache = pristine().join("cache");
    fails_naming(&["eval", "--run", s(&run), "--data", s(&cache)], &what);
    let tracks = testdata("highd-sample/01_tracks.csv.gz");
    fails_naming(
        &[
            "assess",
            "--format",
            "highd",
            "--input",
            s(&tracks),
            "--ego",
            "185",
            "--frame",
            "2427",
            "--run",
            s(&run),
            "--out",
            s(&d.path().join("out")),
        ],
        &what,
    );
}

#[test]
fn a_zero_scale_is_refused_by_eval() {
    let d = tempfile::tempdir().unwrap();
    let run = d.path().join("run");
    copy_dir(&pristine().join("run"), &run);
    let path = run.join("normalization.json");
    let mut norm: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    norm["ov_std"][0] = 0.0.into();
    std::fs::write(&path, serde_json::to_vec(&norm).unwrap()).unwrap();
    trajrisk_model::artefact::record_files(&run, &["normalization.json"]).unwrap();
    let cache = pristine().join("cache");
    fails_naming(
        &["eval", "--run", s(&run), "--data", s(&cache)],
        &["normalization.json", "ov_std", "positive"],
    );
}

#[test]
fn resume_on_a_checkpoint_cut_short_fails_and_keeps_the_run() {
    let d = tempfile::tempdir().unwrap();
    let run = d.path().join("run");
    copy_dir(&pristine().join("run"), &run);
    let ckpt = run.join("checkpoint.safetensors");
    let bytes = std::fs::read(&ckpt).unwrap();
    std::fs::write(&ckpt, &bytes[..bytes.len() / 3]).unwrap();
    let before = snapshot(&run);
    let cache = pristine().join("cache");
    let config = pristine().join("config.toml");
    fails_naming(
        &[
            "train",
            "--data",
            s(&cache),
            "--out",
            s(&run),
            "--config",
            s(&config),
            "--resume",
        ],
        &["checkpoint.safetensors", "cut short"],
    );
    assert_eq!(
        snapshot(&run),
        before,
        "a failed resume changed the run directory"
    );
}
