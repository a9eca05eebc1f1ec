//! `trajrisk baseline`: constant velocity / constant acceleration on a sample cache.

use anyhow::{Context, Result};
use serde_json::json;
use trajrisk_core::HorizonMetrics;
use trajrisk_data::Split;
use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;

use crate::cli::{BaselineArgs, BaselineModel, SplitArg};

pub fn run(args: &BaselineArgs) -> Result<()> {
    let cache = SampleCache::open(&args.data)
        .with_context(|| format!("opening sample cache {}", args.data.display()))?;
    let (model, name) = match args.model {
        BaselineModel::Cv => (Baseline::Cv, "cv"),
        BaselineModel::Ca => (Baseline::Ca, "ca"),
    };
    let split = split_of(args.split);
    let m = score(&cache, model, split)?;
    let split_name = split.map_or("all", Split::name);
    if args.json {
        println!("{}", serde_json::to_string(&to_json(name, split_name, &m))?);
    } else {
        print!("{}", metrics_table(&format!("{name} ({split_name})"), &m));
    }
    Ok(())
}

/// The CLI's split choice as a cache split (`None` = all).
pub fn split_of(s: SplitArg) -> Option<Split> {
    match s {
        SplitArg::Train => Some(Split::Train),
        SplitArg::Val => Some(Split::Val),
        SplitArg::Test => Some(Split::Test),
        SplitArg::All => None,
    }
}

/// The `--json` object of `baseline`.
pub fn to_json(model: &str, split: &str, m: &HorizonMetrics) -> serde_json::Value {
    json!({
        "model": model,
        "split": split,
        "samples": m.samples,
        "rmse_m": m.rmse_m,
        "ade_m": m.ade_m,
        "fde_m": m.fde_m,
    })
}

/// A one-model metrics table (RMSE per horizon, ADE, FDE).
pub fn metrics_table(name: &str, m: &HorizonMetrics) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let heads: Vec<String> = m.horizons_s.iter().map(|h| format!("{h} s")).collect();
    let _ = writeln!(
        out,
        "{:<16} {:>8} {} {:>7} {:>7}",
        "model",
        "samples",
        heads.iter().map(|h| format!("{h:>7}")).collect::<String>(),
        "ADE",
        "FDE"
    );
    let _ = writeln!(
        out,
        "{:<16} {:>8} {} {:>7.3} {:>7.3}",
        name,
        m.samples,
        m.rmse_m
            .iter()
            .map(|r| format!("{r:>7.3}"))
            .collect::<String>(),
        m.ade_m,
        m.fde_m
    );
    out
}
