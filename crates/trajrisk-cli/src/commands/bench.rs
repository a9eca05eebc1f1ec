//! `trajrisk bench`: the engine's training throughput and inference latency on synthetic
//! batches of the paper's shapes (`--manoeuvres`: with the manoeuvre head).

use anyhow::Result;
use trajrisk::runs::with_threads;
use trajrisk_model::bench::{self, BenchOptions};
use trajrisk_model::config::{Manoeuvres, ModelConfig, TrainConfig};

use crate::cli::BenchArgs;

pub fn run(args: &BenchArgs) -> Result<()> {
    let opts = BenchOptions {
        warmup: 3,
        steps: args.steps.max(10),
    };
    let report = with_threads(args.threads, || {
        let config = ModelConfig {
            manoeuvres: if args.manoeuvres {
                Manoeuvres::LateralLongitudinal
            } else {
                Manoeuvres::None
            },
            ..ModelConfig::default()
        };
        bench::run(&config, &TrainConfig::default(), opts)
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!("threads                 {}", report.threads);
        println!("train samples/s         {:.0}", report.train_samples_per_s);
        println!("inference scene of 12   {:.2} ms", report.infer_scene12_ms);
        println!("inference batch of 256  {:.1} ms", report.infer_batch256_ms);
    }
    Ok(())
}
