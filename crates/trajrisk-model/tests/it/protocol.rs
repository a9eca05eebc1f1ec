//! A model trained on one time protocol refuses samples of another (same array shapes, other
//! step), whether it scores them, predicts them or resumes training on them; the error names
//! both protocols.

use trajrisk_core::TimeProtocol;
use trajrisk_model::config::{ModelConfig, RunConfig, TrainConfig};
use trajrisk_model::predictor::Predictor;
use trajrisk_model::synthetic::OwnedSamples;
use trajrisk_model::train::{Silent, TrainData, TrainOptions, train};

fn tiny() -> RunConfig {
    RunConfig {
        model: ModelConfig::tiny(),
        train: TrainConfig {
            batch_size: 8,
            shard_size: 4,
            rmse_epochs: 1,
            nll_epochs: 1,
            ..TrainConfig::default()
        },
        data: None,
    }
}

fn samples(step_s: f64) -> OwnedSamples {
    let m = ModelConfig::tiny();
    let p = TimeProtocol {
        step_s,
        history_len: m.history_len,
        future_len: m.future_len,
    };
    OwnedSamples::highway_with(24, p, 11)
}

fn data(s: &OwnedSamples) -> TrainData<'_> {
    TrainData {
        arrays: s.arrays(),
        train: (0..16).collect(),
        val: (16..24).collect(),
        inputs: None,
    }
}

fn names_both(err: &dyn std::error::Error) {
    let text = err.to_string();
    assert!(text.contains("step_s = 0.2 s"), "{text}");
    assert!(text.contains("step_s = 0.24 s"), "{text}");
}

#[test]
fn scoring_predicting_and_resuming_refuse_another_step() {
    let config = tiny();
    let (ours, theirs) = (samples(0.2), samples(0.24));
    assert_eq!(ours.sv_hist.len(), theirs.sv_hist.len(), "same shapes");

    // Training itself refuses data that contradicts the configuration's protocol.
    let d = tempfile::tempdir().unwrap();
    let err = train(
        d.path(),
        &config,
        &data(&theirs),
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap_err();
    names_both(&err);

    // Interrupted in the second epoch (two steps each): a checkpoint to resume from.
    let aborted = TrainOptions {
        resume: false,
        abort_after_steps: Some(3),
        ..TrainOptions::default()
    };
    let run = tempfile::tempdir().unwrap();
    assert!(train(run.path(), &config, &data(&ours), &aborted, &mut Silent).is_err());
    let resume = TrainOptions {
        resume: true,
        abort_after_steps: None,
        ..TrainOptions::default()
    };
    // Resuming with the cache's protocol adopted into the configuration still names both.
    let mut adopted = config.clone();
    adopted.model.set_protocol(theirs.protocol());
    let err = train(run.path(), &adopted, &data(&theirs), &resume, &mut Silent).unwrap_err();
    names_both(&err);
    train(run.path(), &config, &data(&ours), &resume, &mut Silent).unwrap();

    let mut predictor = Predictor::load(run.path(), 8).unwrap();
    assert_eq!(predictor.config.model.protocol().step_s, 0.2);
    names_both(&predictor.evaluate(&theirs.arrays(), &[0, 1]).unwrap_err());
    names_both(&predictor.predict(&theirs.arrays()).unwrap_err());
    names_both(
        &predictor
            .predict_buffers(&theirs.buffers, theirs.step_s)
            .unwrap_err(),
    );
    assert!(predictor.evaluate(&ours.arrays(), &[0, 1]).is_ok());
}
