//! `trajrisk baseline`: constant velocity / constant acceleration on a sample cache.

use anyhow::Result;
use serde_json::json;
use trajrisk::runs::open_cache;
use trajrisk_cli::report::metrics_table;
use trajrisk_data::Split;
use trajrisk_data::baseline::score;

use crate::cli::BaselineArgs;

pub fn run(args: &BaselineArgs) -> Result<()> {
    let cache = open_cache(&args.data)?;
    let (model, name) = args.model.baseline();
    let split = args.split.split();
    let m = score(&cache, model, split)?;
    let split_name = split.map_or("all", Split::name);
    if args.json {
        let out = json!({
            "model": name,
            "split": split_name,
            "samples": m.samples,
            "rmse_m": m.rmse_m,
            "ade_m": m.ade_m,
            "fde_m": m.fde_m,
        });
        println!("{}", serde_json::to_string(&out)?);
    } else {
        print!("{}", metrics_table(&format!("{name} ({split_name})"), &m));
    }
    Ok(())
}
