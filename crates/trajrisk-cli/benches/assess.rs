//! One scene end to end, as a planner would call it each cycle: 12 surrounding vehicles
//! predicted in one batched call and the full risk map (3 lateral behaviours x 101 a_x, 5 s,
//! TTC to 1 ms); then the same with the uncertainty-aware mode at K = 100. The scene is the
//! first one of the embedded sample recording with 12 fully observed neighbours; the model is
//! the shipped one (embedded in the binary).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use trajrisk::pipeline::{SceneOptions, assess_uncertain, predict_scene};
use trajrisk_data::DataConfig;
use trajrisk_data::context::{local_context, target_samples};
use trajrisk_data::prepare::{Format, NoProgress, read_recordings};
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::predictor::Predictor;
use trajrisk_risk::{RiskConfig, assess};

fn predictor() -> Predictor {
    let shipped = trajrisk_model::shipped::default_model();
    eprintln!("model: {} (embedded)", shipped.label());
    shipped.predictor(64).unwrap()
}

fn bench_assess(c: &mut Criterion) {
    let input = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../testdata/highd-sample");
    let data = DataConfig::default();
    let (units, _) = read_recordings(Format::Highd, &[input], &data, &NoProgress, false).unwrap();
    let rec = &units[0].recording;
    let proto = data.protocol(rec.frame_rate_hz).unwrap();
    let index = FrameIndex::new(rec);
    // The first (ego, frame) on the 1 s grid with 12 neighbours that all have a full history.
    let (ego_id, frame) = rec
        .tracks
        .iter()
        .flat_map(|t| {
            (t.first_frame + 75..=t.last_frame())
                .step_by(25)
                .map(move |f| (t, f))
        })
        .find(|(t, f)| {
            local_context(rec, &index, t.track_id, *f, 100.0).is_ok_and(|ctx| {
                let others: Vec<usize> = ctx.others.iter().copied().take(12).collect();
                others.len() == 12
                    && target_samples(rec, &index, &proto, &others, *f)
                        .1
                        .iter()
                        .all(|&h| h)
            })
        })
        .map(|(t, f)| (t.track_id, f))
        .expect("a scene with 12 neighbours");
    let mut predictor = predictor();
    let config = RiskConfig::default();
    let options = SceneOptions {
        max_others: 12,
        ..SceneOptions::default()
    };
    // A fixed workload for instruction counts (callgrind), independent of the machine's load:
    // `TRAJRISK_ASSESS_REPEAT=N` runs `mean` or `k100` (`TRAJRISK_ASSESS_WORKLOAD`) N times
    // after the setup, instead of the benchmarks; N = 0 measures the setup alone.
    if let Ok(n) = std::env::var("TRAJRISK_ASSESS_REPEAT") {
        let n: usize = n.parse().expect("TRAJRISK_ASSESS_REPEAT is a count");
        let k100 = std::env::var("TRAJRISK_ASSESS_WORKLOAD").is_ok_and(|w| w == "k100");
        for _ in 0..n {
            let ps =
                predict_scene(rec, &index, &proto, ego_id, frame, &mut predictor, options).unwrap();
            let mut mean = assess(&ps.scene, &config).unwrap();
            if k100 {
                std::hint::black_box(assess_uncertain(&ps, &mut mean, &config, 100, 7).unwrap());
            }
            std::hint::black_box(mean);
        }
        return;
    }
    let mut group = c.benchmark_group("assess");
    group.sample_size(20);
    group.bench_function("assess_scene_12", |b| {
        b.iter(|| {
            let ps =
                predict_scene(rec, &index, &proto, ego_id, frame, &mut predictor, options).unwrap();
            assert_eq!(ps.scene.others.len(), 12);
            assess(&ps.scene, &config).unwrap()
        })
    });
    group.bench_function("assess_scene_12_k100", |b| {
        b.iter(|| {
            let ps =
                predict_scene(rec, &index, &proto, ego_id, frame, &mut predictor, options).unwrap();
            let mut mean = assess(&ps.scene, &config).unwrap();
            assess_uncertain(&ps, &mut mean, &config, 100, 7).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench_assess);
criterion_main!(benches);
