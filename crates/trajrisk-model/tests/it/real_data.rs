//! Training on a real sample cache (`trajrisk prepare` output). Ignored by default; run with
//! `TRAJRISK_CACHE=DIR cargo test -p trajrisk-model --test it -- --ignored`.

use trajrisk_data::Split;
use trajrisk_data::cache::SampleCache;
use trajrisk_model::config::{RunConfig, TrainConfig};
use trajrisk_model::inputs::SampleArrays;
use trajrisk_model::predictor::Predictor;
use trajrisk_model::train::{Silent, TrainData, TrainOptions, train};

#[test]
#[ignore = "needs a sample cache: set TRAJRISK_CACHE"]
fn short_training_on_a_real_cache_is_finite_and_evaluates() {
    let dir = std::env::var("TRAJRISK_CACHE").expect("TRAJRISK_CACHE");
    let cache = SampleCache::open(std::path::Path::new(&dir)).unwrap();
    let arrays = SampleArrays::from_cache(&cache).unwrap();
    let config = RunConfig {
        train: TrainConfig {
            rmse_epochs: 1,
            nll_epochs: 1,
            max_train_samples: Some(2048),
            max_val_samples: Some(512),
            ..TrainConfig::default()
        },
        ..RunConfig::default()
    };
    let data = TrainData {
        arrays,
        train: cache.indices(Some(Split::Train)).unwrap(),
        val: cache.indices(Some(Split::Val)).unwrap(),
        inputs: Some(cache.manifest().config.clone()),
    };
    let run = tempfile::tempdir().unwrap();
    let summary = train(
        run.path(),
        &config,
        &data,
        &TrainOptions::default(),
        &mut Silent,
    )
    .unwrap();
    assert!(summary.best_val.is_finite());
    let mut predictor = Predictor::load(run.path(), 256).unwrap();
    let test = cache.indices(Some(Split::Test)).unwrap();
    let m = predictor
        .evaluate(&arrays, &test[..test.len().min(512)])
        .unwrap();
    assert!(m.rmse_m.iter().all(|r| r.is_finite()) && m.nll.unwrap().iter().all(|v| v.is_finite()));
}
