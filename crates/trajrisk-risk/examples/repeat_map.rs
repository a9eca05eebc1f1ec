//! Assesses the benchmark scene (`benches/scene12.rs`: 12 vehicles, 3 x 101 candidates, 5 s)
//! `N` times (default 200) on one thread, for CPU-time measurements that preemption by other
//! processes does not distort:
//!
//! `cargo build --release -p trajrisk-risk --example repeat_map`
//! `N=400 perf stat -e task-clock target/release/examples/repeat_map`

#[path = "../benches/scene12.rs"]
mod scene12;

use trajrisk_risk::{RiskConfig, assess};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = match std::env::var("N") {
        Ok(s) => s.parse().map_err(|e| format!("N={s}: {e}"))?,
        Err(_) => 200,
    };
    let scene = scene12::scene12();
    let config = RiskConfig::default();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let total = pool.install(|| -> Result<f64, trajrisk_risk::RiskError> {
        let mut total = 0.0;
        for _ in 0..n {
            total += assess(&scene, &config)?.recommended().max_risk;
        }
        Ok(total)
    })?;
    // The sum keeps the work from being optimised away, and says the maps were finite.
    println!("{n} maps, sum of the recommended peaks {total:.6}");
    Ok(())
}
