//! Corrupt run directories: every way a run's files can be wrong is an error that names the
//! file and what is wrong, a bad checkpoint leaves the run as it was, and the same inputs give
//! the same bytes.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use trajrisk_model::artefact::{CHECKSUMS_FILE, record_files};
use trajrisk_model::checkpoint::{Loaded, NamedBuffer, save};
use trajrisk_model::config::{ModelConfig, RunConfig};
use trajrisk_model::model::CspGanLstm;
use trajrisk_model::predictor::Predictor;
use trajrisk_model::synthetic::{HIGHWAY_STEP_S, OwnedSamples};
use trajrisk_model::train::{Silent, TrainOptions, files, read_checkpoint, read_weights, train};

use crate::{f32_values, testdata, tiny_run_config, tiny_samples, tiny_train_data};

/// [`tiny_run_config`] with a patience of 5 epochs.
fn tiny_config() -> RunConfig {
    let mut config = tiny_run_config();
    config.train.patience = 5;
    config
}

fn train_into(dir: &Path, config: &RunConfig, options: &TrainOptions) -> Result<(), String> {
    let s = tiny_samples(HIGHWAY_STEP_S, 3);
    train(dir, config, &tiny_train_data(&s), options, &mut Silent)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// A finished tiny run, trained once per test binary and copied for each corruption.
fn pristine() -> &'static Path {
    static RUN: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        train_into(dir.path(), &tiny_config(), &TrainOptions::default()).unwrap();
        dir
    })
    .path()
}

fn copy_run() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(pristine()).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), dir.path().join(entry.file_name())).unwrap();
    }
    dir
}

fn load_err(run: &Path) -> String {
    match Predictor::load(run, 4) {
        Ok(_) => panic!("a corrupt run loaded"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(err: &str, parts: &[&str]) {
    for p in parts {
        assert!(err.contains(p), "`{p}` missing from: {err}");
    }
}

/// Rewrites the weights with `edit` applied to the tensors, then records the new checksums:
/// a file that is intact on disk but was written by something else.
fn rewrite_weights(run: &Path, edit: impl FnOnce(&mut BTreeMap<String, (Vec<usize>, Vec<f32>)>)) {
    let path = run.join(files::WEIGHTS);
    let bytes = std::fs::read(&path).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)> = st
        .tensors()
        .into_iter()
        .map(|(name, view)| (name, (view.shape().to_vec(), f32_values(view.data()))))
        .collect();
    edit(&mut tensors);
    let specs: Vec<_> = {
        let mut layout = trajrisk_model::params::ParamLayout::default();
        for (name, (shape, _)) in &tensors {
            layout.add(
                name,
                shape,
                trajrisk_model::params::Init::Uniform { bound: 0.0 },
            );
        }
        layout.specs().to_vec()
    };
    let flat: Vec<f32> = tensors
        .values()
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    save(
        &path,
        &specs,
        &[NamedBuffer {
            prefix: "",
            flat: &flat,
        }],
        HashMap::new(),
    )
    .unwrap();
    record_files(run, &[files::WEIGHTS]).unwrap();
}

#[test]
fn the_shipped_model_passes_the_checks() {
    let shipped =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/csp-gan-lstm-highd-sim");
    Predictor::load(&shipped, 4).unwrap();
}

#[test]
fn a_pristine_run_loads() {
    Predictor::load(pristine(), 4).unwrap();
}

#[test]
fn weights_cut_short_or_bit_flipped_are_named() {
    let run = copy_run();
    let path = run.path().join(files::WEIGHTS);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert_names(
        &load_err(run.path()),
        &["model.safetensors", "cut short", "checksums.json"],
    );
    let mut flipped = bytes.clone();
    let k = flipped.len() - 7;
    flipped[k] ^= 0x04;
    std::fs::write(&path, &flipped).unwrap();
    assert_names(
        &load_err(run.path()),
        &["model.safetensors", "content changed"],
    );
}

#[test]
fn a_missing_extra_or_misshaped_tensor_is_named() {
    let run = copy_run();
    rewrite_weights(run.path(), |t| {
        let first = t.keys().next().unwrap().clone();
        t.remove(&first);
    });
    assert_names(&load_err(run.path()), &["model.safetensors", "tensor `"]);

    let run = copy_run();
    rewrite_weights(run.path(), |t| {
        t.insert("extra.weight".to_owned(), (vec![2], vec![0.0, 0.0]));
    });
    assert_names(
        &load_err(run.path()),
        &[
            "model.safetensors",
            "extra.weight",
            "not a tensor of this model",
        ],
    );

    let run = copy_run();
    rewrite_weights(run.path(), |t| {
        let (shape, _) = t.values_mut().find(|(s, _)| s.len() == 2).unwrap();
        shape.swap(0, 1);
        if shape[0] == shape[1] {
            shape[0] += 1;
        }
    });
    let err = load_err(run.path());
    assert!(
        err.contains("model.safetensors") && (err.contains("shape") || err.contains("safetensors")),
        "{err}"
    );
}

#[test]
fn nan_or_infinite_weights_are_refused_on_load() {
    for bad in [f32::NAN, f32::INFINITY] {
        let run = copy_run();
        rewrite_weights(run.path(), |t| {
            t.values_mut().last().unwrap().1[0] = bad;
        });
        assert_names(
            &load_err(run.path()),
            &["model.safetensors", "not a finite number"],
        );
    }
}

#[test]
fn finite_weights_that_overflow_are_refused_on_prediction() {
    // Found by the run_dir fuzzer: huge but finite weights loaded and predicted NaN.
    let run = copy_run();
    rewrite_weights(run.path(), |t| {
        for (_, v) in t.values_mut() {
            v.iter_mut().for_each(|w| *w = 3.0e38);
        }
    });
    let mut p = Predictor::load(run.path(), 4).unwrap();
    let m = ModelConfig::tiny();
    let s = OwnedSamples::highway(3, m.history_len, m.future_len, 9);
    let err = p.predict(&s.arrays()).unwrap_err().to_string();
    assert_names(&err, &["model.safetensors", "non-finite prediction"]);
    let err = p.evaluate(&s.arrays(), &[0, 1, 2]).unwrap_err().to_string();
    assert_names(&err, &["model.safetensors", "non-finite prediction"]);
}

#[test]
fn a_normalisation_with_zero_negative_or_nan_scales_is_refused() {
    for (field, value) in [
        ("ov_std", "0.0"),
        ("sv_std", "-1.5"),
        ("target_scale_m", "0.0"),
        ("ov_mean", "NaN"),
    ] {
        let run = copy_run();
        let path = run.path().join(files::NORMALIZATION);
        let mut norm: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let v: f64 = value.parse().unwrap();
        let slot = match field {
            "target_scale_m" => &mut norm[field][3][1],
            _ => &mut norm[field][2],
        };
        // serde_json writes NaN as null, which the reader refuses as well.
        *slot = serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into);
        std::fs::write(&path, serde_json::to_vec(&norm).unwrap()).unwrap();
        record_files(run.path(), &[files::NORMALIZATION]).unwrap();
        let err = load_err(run.path());
        if v.is_nan() {
            // JSON has no NaN: the parser names the position instead.
            assert_names(&err, &["normalization.json", "line 1 column"]);
        } else {
            assert_names(&err, &["normalization.json", field, "positive"]);
        }
    }
}

#[test]
fn a_config_beyond_the_limits_is_refused_before_allocating() {
    let run = copy_run();
    let path = run.path().join(files::CONFIG);
    let text = std::fs::read_to_string(&path).unwrap();
    let text = text.replace("encoder_size = 5", "encoder_size = 4000000000");
    std::fs::write(&path, text).unwrap();
    record_files(run.path(), &[files::CONFIG]).unwrap();
    assert_names(
        &load_err(run.path()),
        &["config.toml", "model.encoder_size", "between 1 and"],
    );
}

#[test]
fn a_run_without_checksums_is_refused_with_the_reason() {
    let run = copy_run();
    std::fs::remove_file(run.path().join(CHECKSUMS_FILE)).unwrap();
    assert_names(
        &load_err(run.path()),
        &["checksums.json", "cannot be checked"],
    );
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
fn resume_on_a_bad_checkpoint_fails_and_writes_nothing() {
    let mut config = tiny_config();
    config.train.rmse_epochs = 2;
    config.train.nll_epochs = 1;
    let run = tempfile::tempdir().unwrap();
    // Killed in the second epoch: a good checkpoint of epoch 0 and its best weights.
    let abort = TrainOptions {
        abort_after_steps: Some(3),
        ..TrainOptions::default()
    };
    assert!(
        train_into(run.path(), &config, &abort)
            .unwrap_err()
            .contains("aborted")
    );
    let ckpt = run.path().join(files::CHECKPOINT);
    let good = std::fs::read(&ckpt).unwrap();
    let resume = TrainOptions {
        resume: true,
        ..TrainOptions::default()
    };
    for bad in [
        good[..good.len() - 100].to_vec(),
        good[..40].to_vec(),
        Vec::new(),
    ] {
        std::fs::write(&ckpt, &bad).unwrap();
        let before = snapshot(run.path());
        let err = train_into(run.path(), &config, &resume).unwrap_err();
        assert_names(&err, &["checkpoint.safetensors", "cut short"]);
        assert_eq!(
            snapshot(run.path()),
            before,
            "a failed resume changed the run"
        );
    }
    // The good checkpoint back: the resume goes through and ends as a run never interrupted.
    std::fs::write(&ckpt, &good).unwrap();
    read_checkpoint(run.path(), &config).unwrap();
    train_into(run.path(), &config, &resume).unwrap();
    let straight = tempfile::tempdir().unwrap();
    train_into(straight.path(), &config, &TrainOptions::default()).unwrap();
    let model = CspGanLstm::new(&config.model);
    assert_eq!(
        read_weights(&run.path().join(files::WEIGHTS), &model).unwrap(),
        read_weights(&straight.path().join(files::WEIGHTS), &model).unwrap()
    );
}

#[test]
fn the_same_inputs_give_the_same_bytes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    train_into(a.path(), &tiny_config(), &TrainOptions::default()).unwrap();
    train_into(b.path(), &tiny_config(), &TrainOptions::default()).unwrap();
    let (mut sa, mut sb) = (snapshot(a.path()), snapshot(b.path()));
    // metrics.jsonl carries the measured throughput (samples/s), which no rerun reproduces.
    assert!(sa.remove(files::METRICS).is_some() && sb.remove(files::METRICS).is_some());
    assert_eq!(sa.keys().collect::<Vec<_>>(), sb.keys().collect::<Vec<_>>());
    for (name, bytes) in &sa {
        assert!(
            bytes == &sb[name],
            "{name} differs between two identical runs"
        );
    }
    // The header of a safetensors file is in canonical order, not HashMap order.
    let loaded = Loaded::read(&a.path().join(files::CHECKPOINT)).unwrap();
    assert!(loaded.metadata().unwrap().contains_key("train_state"));
}

/// Replays the inputs the fuzzers found (`testdata/fuzz/run_dir/`, `testdata/fuzz/checkpoint/`):
/// each is split into the run's files as the fuzz target does; loading and predicting must
/// give an error or finite results, never a panic.
#[test]
fn fuzz_findings_replay_without_panics() {
    const SEP: &[u8] = b"\n%%trajrisk-fuzz%%\n";
    let root = testdata("fuzz");
    let mut replayed = 0;
    for (target, third) in [
        ("run_dir", files::WEIGHTS),
        ("checkpoint", files::CHECKPOINT),
    ] {
        let Ok(entries) = std::fs::read_dir(root.join(target)) else {
            continue;
        };
        for entry in entries {
            let input = std::fs::read(entry.unwrap().path()).unwrap();
            let mut parts: Vec<&[u8]> = Vec::new();
            let mut rest = input.as_slice();
            while parts.len() < 2 {
                match rest.windows(SEP.len()).position(|w| w == SEP) {
                    Some(k) => {
                        parts.push(&rest[..k]);
                        rest = &rest[k + SEP.len()..];
                    }
                    None => break,
                }
            }
            parts.push(rest);
            let run = tempfile::tempdir().unwrap();
            let names = [files::CONFIG, files::NORMALIZATION, third];
            for (name, bytes) in names.iter().zip(&parts) {
                std::fs::write(run.path().join(name), bytes).unwrap();
            }
            record_files(run.path(), &names[..parts.len()]).unwrap();
            replayed += 1;
            if target == "checkpoint" {
                if let Ok(config) = trajrisk_model::train::read_config(run.path())
                    && let Ok(r) = read_checkpoint(run.path(), &config)
                {
                    assert!(r.params.iter().all(|v| v.is_finite()));
                }
                continue;
            }
            if let Ok(mut p) = Predictor::load(run.path(), 2) {
                let m = p.config.model.clone();
                let s = OwnedSamples::highway(2, m.history_len, m.future_len, 1);
                if let Ok(preds) = p.predict(&s.arrays()) {
                    for g in preds.iter().flat_map(|p| &p.steps) {
                        assert!(g.mu_x_m.is_finite() && g.sigma_x_m.is_finite());
                    }
                }
            }
        }
    }
    assert!(
        replayed > 0,
        "no fuzz findings found under {}",
        root.display()
    );
}

/// A full disk during training (a 1 MiB tmpfs filled up after the first epoch, so it needs
/// root; `.ci/run` runs it when it is root): the resume fails with an error naming the file and
/// the full disk, the last good checkpoint and weights still load, and no temporary file is left.
#[test]
#[ignore = "needs root to mount a 1 MiB tmpfs: cargo test -p trajrisk-model --test it full_disk -- --ignored"]
fn training_on_a_full_disk_fails_clearly_and_keeps_the_last_good_files() {
    let d = tempfile::tempdir().unwrap();
    let mnt = d.path().join("tiny");
    std::fs::create_dir(&mnt).unwrap();
    let mounted = std::process::Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=1m",
            "tmpfs",
            mnt.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|st| st.success());
    // Run on purpose (it is ignored otherwise): a disk that cannot be filled is a failure.
    assert!(
        mounted,
        "cannot mount a tmpfs at {} (not root?)",
        mnt.display()
    );
    struct Unmount<'a>(&'a Path);
    impl Drop for Unmount<'_> {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(self.0).status();
        }
    }
    let _guard = Unmount(&mnt);
    let run = mnt.join("run");
    let mut config = tiny_config();
    config.train.rmse_epochs = 3;
    let abort = TrainOptions {
        abort_after_steps: Some(3),
        ..TrainOptions::default()
    };
    assert!(
        train_into(&run, &config, &abort)
            .unwrap_err()
            .contains("aborted")
    );
    let before = snapshot(&run);
    // Fill what is left of the disk.
    let mut filler = std::fs::File::create(mnt.join("filler")).unwrap();
    let block = vec![0u8; 4096];
    while std::io::Write::write_all(&mut filler, &block).is_ok() {}
    drop(filler);
    let resume = TrainOptions {
        resume: true,
        ..TrainOptions::default()
    };
    let err = train_into(&run, &config, &resume).unwrap_err();
    assert!(
        err.contains("No space left on device") && err.contains("run/"),
        "{err}"
    );
    std::fs::remove_file(mnt.join("filler")).unwrap();
    read_checkpoint(&run, &config).unwrap();
    let model = CspGanLstm::new(&config.model);
    read_weights(&run.join(files::WEIGHTS), &model).unwrap();
    let after = snapshot(&run);
    for name in [
        files::CHECKPOINT,
        files::WEIGHTS,
        files::CONFIG,
        files::NORMALIZATION,
    ] {
        assert!(after[name] == before[name], "{name} changed");
    }
    assert!(
        after.keys().all(|n| !n.ends_with(".tmp")),
        "{:?}",
        after.keys()
    );
}
