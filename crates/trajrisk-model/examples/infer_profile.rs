//! Profiling helper: repeated inference of one batch (`infer_profile N ITERS`).
#![allow(clippy::unwrap_used, clippy::expect_used)]
use trajrisk_model::{
    config::ModelConfig, engine::Engine, inputs::Normalization, synthetic::OwnedSamples,
};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(12);
    let iters: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(200);
    let config = ModelConfig::default();
    let s = OwnedSamples::highway(n, 16, 25, 1);
    let idx: Vec<usize> = (0..n).collect();
    let norm = Normalization::fit(&s.arrays(), &idx, &config);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        let mut engine = Engine::new(&config, n, n);
        let params = engine.model.init_params(0);
        let start = std::time::Instant::now();
        for _ in 0..iters {
            engine.forward_visit(&params, &norm, &s.arrays(), &idx, 0.0, |_, _, _| {});
        }
        println!(
            "{:.3} ms per batch of {n}",
            start.elapsed().as_secs_f64() * 1e3 / iters as f64
        );
    });
}
