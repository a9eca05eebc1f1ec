//! A model trained on one time protocol refuses samples of another (same array shapes, other
//! step), whether it scores them, predicts them or resumes training on them; the error names
//! both protocols.

use trajrisk_model::predictor::Predictor;
use trajrisk_model::train::{Silent, TrainOptions, train};

use crate::{tiny_run_config, tiny_samples, tiny_train_data};

fn names_both(err: &dyn std::error::Error) {
    let text = err.to_string();
    assert!(text.contains("step_s = 0.2 s"), "{text}");
    assert!(text.contains("step_s = 0.24 s"), "{text}");
}

#[test]
fn scoring_predicting_and_resuming_refuse_another_step() {
    let config = tiny_run_config();
    let (ours, theirs) = (tiny_samples(0.2, 11), tiny_samples(0.24, 11));
    assert_eq!(ours.sv_hist.len(), theirs.sv_hist.len(), "same shapes");
    let (our_data, their_data) = (tiny_train_data(&ours), tiny_train_data(&theirs));

    // Training itself refuses data that contradicts the configuration's protocol.
    let d = tempfile::tempdir().unwrap();
    let err = train(
        d.path(),
        &config,
        &their_data,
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
    assert!(train(run.path(), &config, &our_data, &aborted, &mut Silent).is_err());
    let resume = TrainOptions {
        resume: true,
        abort_after_steps: None,
        ..TrainOptions::default()
    };
    // Resuming with the cache's protocol adopted into the configuration still names both.
    let mut adopted = config.clone();
    adopted.model.set_protocol(theirs.protocol());
    let err = train(run.path(), &adopted, &their_data, &resume, &mut Silent).unwrap_err();
    names_both(&err);
    train(run.path(), &config, &our_data, &resume, &mut Silent).unwrap();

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
