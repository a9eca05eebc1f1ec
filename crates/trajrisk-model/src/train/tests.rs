//! Training runs on synthetic samples: resume, fine-tuning, run files, kept weights.

use super::*;
use crate::config::{ModelConfig, TrainConfig};
use crate::model::CspGanLstm;
use crate::synthetic::OwnedSamples;

fn tiny_run() -> (RunConfig, OwnedSamples) {
    let model = ModelConfig::tiny();
    let samples = OwnedSamples::highway(40, model.history_len, model.future_len, 3);
    let config = RunConfig {
        model,
        train: TrainConfig {
            batch_size: 8,
            shard_size: 4,
            rmse_epochs: 2,
            nll_epochs: 2,
            patience: 5,
            ..TrainConfig::default()
        },
        data: None,
    };
    (config, samples)
}

fn data(s: &OwnedSamples) -> TrainData<'_> {
    TrainData {
        arrays: s.arrays(),
        train: (0..32).collect(),
        val: (32..40).collect(),
        inputs: None,
    }
}

#[test]
fn resumed_run_ends_with_the_same_weights() {
    let (config, samples) = tiny_run();
    let straight = tempfile::tempdir().unwrap();
    let summary = train(
        straight.path(),
        &config,
        &data(&samples),
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    assert_eq!(summary.epochs, 4);
    let interrupted = tempfile::tempdir().unwrap();
    // Killed mid-epoch 1 (4 batches per epoch), then in epoch 2, then resumed to the end.
    for (resume, abort) in [(false, Some(6)), (true, Some(3)), (true, None)] {
        let opts = TrainOptions {
            resume,
            abort_after_steps: abort,
            ..TrainOptions::default()
        };
        let result = train(
            interrupted.path(),
            &config,
            &data(&samples),
            &opts,
            &mut Silent,
        );
        match abort {
            Some(_) => assert!(matches!(result, Err(ModelError::Aborted { .. }))),
            None => assert_eq!(result.unwrap().epochs, 4),
        }
    }
    let model = CspGanLstm::new(&config.model);
    for file in [files::WEIGHTS, files::CHECKPOINT] {
        let a = read_weights(&straight.path().join(file), &model).unwrap();
        let b = read_weights(&interrupted.path().join(file), &model).unwrap();
        assert!(
            a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{file} differs"
        );
    }
    let lines = |d: &Path| {
        fs::read_to_string(d.join(files::METRICS))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(lines(straight.path()), 4);
    assert_eq!(lines(interrupted.path()), 4);
    // A second fresh start into a used directory is refused.
    assert!(matches!(
        train(
            straight.path(),
            &config,
            &data(&samples),
            &TrainOptions::default(),
            &mut Silent
        ),
        Err(ModelError::RunDir { .. })
    ));
}

#[test]
fn a_run_started_from_another_runs_weights_starts_from_exactly_those() {
    let (config, samples) = tiny_run();
    let base = tempfile::tempdir().unwrap();
    train(
        base.path(),
        &config,
        &data(&samples),
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    let model = CspGanLstm::new(&config.model);
    let base_weights = read_weights(&base.path().join(files::WEIGHTS), &model).unwrap();
    // With a learning rate of 1e-30 no step moves a weight by more than about 1e-30 (Adam's
    // step is bounded by the rate): what the fine-tuned run keeps is what it started
    // from, which must be the base run's weights, not a fresh seed's.
    let mut frozen = config.clone();
    frozen.train.seed = 7;
    frozen.train.adam.lr = 1e-30;
    frozen.train.rmse_epochs = 1;
    frozen.train.nll_epochs = 0;
    let init = TrainOptions {
        init: Some(base.path().to_owned()),
        ..TrainOptions::default()
    };
    let tuned = tempfile::tempdir().unwrap();
    train(tuned.path(), &frozen, &data(&samples), &init, &mut Silent).unwrap();
    let kept = read_weights(&tuned.path().join(files::WEIGHTS), &model).unwrap();
    assert!(
        base_weights
            .iter()
            .zip(&kept)
            .all(|(a, b)| (a - b).abs() <= 1e-20)
    );
    let fresh = model.init_params(7);
    assert!(fresh.iter().zip(&kept).any(|(a, b)| (a - b).abs() > 1e-3));
    let norm = |d: &Path| fs::read_to_string(d.join(files::NORMALIZATION)).unwrap();
    assert_eq!(norm(base.path()), norm(tuned.path()));

    // Fine-tuning for real, killed and resumed, ends where an uninterrupted one does.
    let mut ft = config.clone();
    ft.train.adam.lr = 1e-3;
    let straight = tempfile::tempdir().unwrap();
    train(straight.path(), &ft, &data(&samples), &init, &mut Silent).unwrap();
    let resumed = tempfile::tempdir().unwrap();
    for (resume, abort) in [(false, Some(5)), (true, None)] {
        let opts = TrainOptions {
            resume,
            abort_after_steps: abort,
            ..init.clone()
        };
        let _ = train(resumed.path(), &ft, &data(&samples), &opts, &mut Silent);
    }
    let a = read_weights(&straight.path().join(files::WEIGHTS), &model).unwrap();
    let b = read_weights(&resumed.path().join(files::WEIGHTS), &model).unwrap();
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));

    // Another network or another time protocol is refused, naming both runs.
    for change in [0, 1] {
        let mut other = config.clone();
        if change == 0 {
            other.model.decoder_size += 1;
        } else {
            other.model.future_len -= 1;
        }
        let dir = tempfile::tempdir().unwrap();
        let shorter = OwnedSamples::highway(40, other.model.history_len, other.model.future_len, 3);
        let err = train(dir.path(), &other, &data(&shorter), &init, &mut Silent)
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(err.contains(&base.path().display().to_string()), "{err}");
        assert!(err.contains(&dir.path().display().to_string()), "{err}");
        let what = if change == 0 { "[model]" } else { "protocol" };
        assert!(err.contains(what), "{err}");
        assert!(
            !dir.path().join(files::CONFIG).exists(),
            "nothing written on refusal"
        );
    }
}

#[test]
fn training_lowers_the_validation_error_and_writes_the_run_files() {
    let (mut config, samples) = tiny_run();
    config.train.adam.lr = 5e-3;
    config.train.rmse_epochs = 4;
    config.train.nll_epochs = 0;
    let dir = tempfile::tempdir().unwrap();
    train(
        dir.path(),
        &config,
        &data(&samples),
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    for f in [
        files::CONFIG,
        files::NORMALIZATION,
        files::WEIGHTS,
        files::CHECKPOINT,
        files::METRICS,
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    let text = fs::read_to_string(dir.path().join(files::METRICS)).unwrap();
    let epochs: Vec<EpochMetrics> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(
        epochs.last().unwrap().val_loss < epochs[0].val_loss,
        "{epochs:?}"
    );
    assert_eq!(read_config(dir.path()).unwrap(), config);
}

#[test]
fn kept_weights_have_the_best_validation_nll_and_are_calibrated() {
    let (mut config, samples) = tiny_run();
    config.train.adam.lr = 5e-3;
    let d = data(&samples);
    // The same seed without NLL epochs: its kept weights are the RMSE phase's best.
    let mut rmse_only = config.clone();
    rmse_only.train.nll_epochs = 0;
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    train(
        a.path(),
        &rmse_only,
        &d,
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    train(b.path(), &config, &d, &TrainOptions::default(), &mut Silent).unwrap();
    let mut engine = Engine::new(&config.model, 8, 4);
    let norm = read_normalization(b.path(), &config.model).unwrap();
    let nll_of = |engine: &mut Engine, dir: &Path| {
        let w = read_weights(&dir.join(files::WEIGHTS), &engine.model).unwrap();
        engine.mean_loss(&w, &norm, &d.arrays, &d.val, LossKind::Nll)
    };
    let kept = nll_of(&mut engine, b.path());
    assert!(kept <= nll_of(&mut engine, a.path()) + 1e-9);
    let text = fs::read_to_string(b.path().join(files::METRICS)).unwrap();
    for line in text.lines() {
        let m: EpochMetrics = serde_json::from_str(line).unwrap();
        if m.phase == LossKind::Nll {
            assert!(kept <= m.val_loss + 1e-9, "{kept} > {m:?}");
        }
    }
    // calibration.json is written and applied by the predictor; on the split it was
    // fitted on it never raises the NLL at any reported horizon.
    let mut predictor = crate::predictor::Predictor::load(b.path(), 8).unwrap();
    let cal = predictor.calibration().cloned().unwrap();
    assert_eq!(cal.variance_scale.len(), config.model.future_len);
    let calibrated = predictor.evaluate(&d.arrays, &d.val).unwrap();
    let mut raw = predictor.with_calibration(None);
    let uncalibrated = raw.evaluate(&d.arrays, &d.val).unwrap();
    for (c, u) in calibrated
        .nll
        .unwrap()
        .iter()
        .zip(uncalibrated.nll.unwrap())
    {
        assert!(*c <= u + 1e-9, "{c} > {u}");
    }
}

#[test]
fn a_run_with_modes_drops_unlabelled_windows_and_scores_its_modes() {
    let (mut config, mut samples) = tiny_run();
    config.model.manoeuvres = crate::config::Manoeuvres::LateralLongitudinal;
    // Two training windows and one validation window without a lane: left out, counted.
    for i in [3, 10, 35] {
        samples.manoeuvre[2 * i] = trajrisk_data::manoeuvre::UNKNOWN;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = data(&samples);
    let summary = train(
        dir.path(),
        &config,
        &d,
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    assert_eq!(summary.unlabelled, [2, 1]);
    let text = fs::read_to_string(dir.path().join(files::CONFIG)).unwrap();
    assert!(
        text.contains("manoeuvres = \"lateral_longitudinal\""),
        "{text}"
    );
    let mut p = crate::predictor::Predictor::load(dir.path(), 16).unwrap();
    let modes = p.predict_modes(&d.arrays).unwrap();
    assert_eq!(modes.len(), 40);
    for m in &modes {
        assert_eq!((m.probability.len(), m.modes.len()), (6, 6));
        assert!((m.probability.iter().sum::<f64>() - 1.0).abs() < 1e-6);
    }
    // `predict` is the most probable mode. Decoded alone it shares its products with fewer
    // rows, which `gemm` may round differently at this network's tiny sizes: equal to f32
    // precision, where another mode differs by far more.
    let single = p.predict(&d.arrays).unwrap();
    let best = &modes[7].modes[modes[7].most_probable()];
    assert_eq!(single[7].steps.len(), best.steps.len());
    for (a, b) in single[7].steps.iter().zip(&best.steps) {
        let (a, b) = (
            [a.mu_x_m, a.mu_y_m, a.sigma_x_m, a.sigma_y_m, a.rho],
            [b.mu_x_m, b.mu_y_m, b.sigma_x_m, b.sigma_y_m, b.rho],
        );
        for (u, v) in a.iter().zip(&b) {
            assert!((u - v).abs() <= 1e-5 * u.abs().max(1.0), "{a:?} vs {b:?}");
        }
    }
    let metrics = p.evaluate(&d.arrays, &d.val).unwrap();
    let mm = metrics.modes.clone().unwrap();
    assert_eq!(mm.modes, 6);
    assert!(
        mm.min_fde_m <= metrics.fde_m + 1e-9,
        "{mm:?} vs {}",
        metrics.fde_m
    );
    assert!(mm.manoeuvre_accuracy.is_some() && mm.brier_lateral.is_some());
    let json = serde_json::to_value(&metrics).unwrap();
    for key in [
        "modes",
        "min_ade_m",
        "min_fde_m",
        "miss_rate_2m",
        "manoeuvre_accuracy",
    ] {
        assert!(json.get(key).is_some(), "{key} missing in {json}");
    }
    assert!(metrics.coverage_1sigma_x.is_none());
    // Without labels, a network with modes cannot train.
    let unlabelled = TrainData {
        arrays: SampleArrays {
            manoeuvre: None,
            ..d.arrays
        },
        ..d.clone()
    };
    let err = train(
        tempfile::tempdir().unwrap().path(),
        &config,
        &unlabelled,
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap_err();
    assert!(err.to_string().contains("no manoeuvre labels"), "{err}");
}

/// A unimodal run of one RMSE epoch on the tiny samples: its directory, configuration,
/// samples and summary.
fn one_epoch_run() -> (tempfile::TempDir, RunConfig, OwnedSamples, TrainSummary) {
    let (mut config, samples) = tiny_run();
    config.train.rmse_epochs = 1;
    config.train.nll_epochs = 0;
    let dir = tempfile::tempdir().unwrap();
    let summary = train(
        dir.path(),
        &config,
        &data(&samples),
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    (dir, config, samples, summary)
}

#[test]
fn a_unimodal_run_does_not_name_the_manoeuvre_head() {
    // So binaries that predate the head keep reading unimodal runs.
    let (dir, _, samples, summary) = one_epoch_run();
    assert_eq!(summary.unlabelled, [0, 0]);
    let text = fs::read_to_string(dir.path().join(files::CONFIG)).unwrap();
    assert!(!text.contains("manoeuvres"), "{text}");
    let mut p = crate::predictor::Predictor::load(dir.path(), 16).unwrap();
    let modes = p.predict_modes(&data(&samples).arrays).unwrap();
    assert!(
        modes
            .iter()
            .all(|m| m.probability == [1.0] && m.modes.len() == 1)
    );
    assert!(
        p.evaluate(&data(&samples).arrays, &data(&samples).val)
            .unwrap()
            .modes
            .is_none()
    );
}

#[test]
fn a_run_written_before_the_floor_existed_reads_as_the_papers_head() {
    // Such a run's config.toml has no `min_sigma_m` or `target_scale`: it trained without a
    // floor, whatever today's default.
    let (dir, ..) = one_epoch_run();
    let text = fs::read_to_string(dir.path().join(files::CONFIG)).unwrap();
    let old: String = text
        .lines()
        .filter(|l| !l.starts_with("min_sigma_m") && !l.starts_with("target_scale"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(old, text);
    crate::artefact::write_recorded(dir.path(), files::CONFIG, old.as_bytes()).unwrap();
    fs::write(dir.path().join(files::CONFIG), &old).unwrap();
    let read = read_config(dir.path()).unwrap();
    assert_eq!(read.model.min_sigma_m, 0.0);
    assert_eq!(read.model.target_scale, crate::config::TargetScale::PerStep);
    assert_eq!(ModelConfig::default().min_sigma_m, 0.02);
}
