//! `cargo run --release -p trajrisk-model --example bench_quick [threads] [shard_size]`: the
//! figures of `trajrisk bench` without the CLI.
#![allow(clippy::unwrap_used, clippy::expect_used)]

fn main() {
    let threads: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(2);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let report = pool.install(|| {
        trajrisk_model::bench::run(
            &trajrisk_model::config::ModelConfig::default(),
            &trajrisk_model::config::TrainConfig {
                shard_size: std::env::args()
                    .nth(2)
                    .map(|s| s.parse().unwrap())
                    .unwrap_or(64),
                ..Default::default()
            },
            trajrisk_model::bench::BenchOptions::default(),
        )
    });
    println!("{}", serde_json::to_string(&report).unwrap());
}
