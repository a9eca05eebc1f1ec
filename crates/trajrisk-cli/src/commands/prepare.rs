//! `trajrisk prepare`: recordings to a sample cache.

use std::time::Instant;

use anyhow::{Context, Result};
use trajrisk::config::RunFile;
use trajrisk::progress::Bar;
use trajrisk_cli::report::prepare_table;
use trajrisk_data::prepare::prepare;

use crate::cli::PrepareArgs;

pub fn run(args: &PrepareArgs) -> Result<()> {
    let config = RunFile::load(args.config.as_deref())?.data().clone();
    let start = Instant::now();
    let bar = Bar::new(false);
    let result = prepare(args.format.format(), &args.input, &args.out, &config, &bar);
    bar.finish();
    let summary = result.with_context(|| format!("preparing {}", args.out.display()))?;
    let elapsed_s = start.elapsed().as_secs_f64();
    if args.json {
        let mut value = serde_json::to_value(&summary)?;
        value["elapsed_s"] = serde_json::json!(elapsed_s);
        println!("{}", serde_json::to_string(&value)?);
    } else {
        print!("{}", prepare_table(&summary));
        println!(
            "wrote {} windows to {} in {elapsed_s:.2} s",
            summary.windows.total(),
            summary.out.display()
        );
    }
    Ok(())
}
