//! `trajrisk eval`: score a trained run on a split of a sample cache with the shared metrics.

use anyhow::{Context, Result};
use serde_json::json;
use trajrisk_data::Split;
use trajrisk_data::cache::SampleCache;
use trajrisk_model::predictor::Predictor;

use super::train::{sample_arrays, with_threads};
use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> Result<()> {
    let cache = SampleCache::open(&args.data)
        .with_context(|| format!("opening sample cache {}", args.data.display()))?;
    let split = super::baseline::split_of(args.split);
    let m = evaluate_run(&args.run, &cache, split, args.threads)?;
    let split_name = split.map_or("all", Split::name);
    if args.json {
        let out = json!({
            "samples": m.samples,
            "rmse_m": m.rmse_m,
            "nll": m.nll,
            "ade_m": m.ade_m,
            "fde_m": m.fde_m,
        });
        println!("{}", serde_json::to_string(&out)?);
    } else {
        print!(
            "{}",
            super::baseline::metrics_table(&format!("model ({split_name})"), &m)
        );
        if let Some(nll) = &m.nll {
            let cells: Vec<String> = nll.iter().map(|v| format!("{v:>7.3}")).collect();
            println!("{:<16} {:>8} {}", "NLL", "", cells.join(""));
        }
    }
    Ok(())
}

/// Scores the run in `run` on `split` of `cache` (all samples for `None`).
pub fn evaluate_run(
    run: &std::path::Path,
    cache: &SampleCache,
    split: Option<Split>,
    threads: Option<usize>,
) -> Result<trajrisk_core::HorizonMetrics> {
    let arrays = sample_arrays(cache)?;
    let indices = cache.indices(split)?;
    with_threads(threads, || -> Result<_> {
        let mut predictor =
            Predictor::load(run, 256).with_context(|| format!("loading run {}", run.display()))?;
        Ok(predictor.evaluate(&arrays, &indices)?)
    })?
}
