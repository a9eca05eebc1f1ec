//! `trajrisk prepare`: recordings to a sample cache.

use std::time::Instant;

use anyhow::{Context, Result};
use trajrisk_data::DataConfig;
use trajrisk_data::prepare::{Format, Summary, prepare};

use crate::cli::{DatasetFormat, PrepareArgs};
use crate::config::load_table;
use crate::progress::Bar;

pub fn run(args: &PrepareArgs) -> Result<()> {
    let config: DataConfig = load_table(args.config.as_deref(), "data")?;
    let format = format_of(args.format);
    let start = Instant::now();
    let bar = Bar::new(false);
    let result = prepare(format, &args.input, &args.out, &config, &bar);
    bar.finish();
    let summary = result.with_context(|| format!("preparing {}", args.out.display()))?;
    let elapsed_s = start.elapsed().as_secs_f64();
    if args.json {
        let mut value = serde_json::to_value(&summary)?;
        value["elapsed_s"] = serde_json::json!(elapsed_s);
        println!("{}", serde_json::to_string(&value)?);
    } else {
        print!("{}", table(&summary));
        println!(
            "wrote {} windows to {} in {elapsed_s:.2} s",
            summary.windows.total(),
            summary.out.display()
        );
    }
    Ok(())
}

/// The CLI's dataset format as the data crate's.
pub fn format_of(f: DatasetFormat) -> Format {
    match f {
        DatasetFormat::Highd => Format::Highd,
        DatasetFormat::Ngsim => Format::Ngsim,
    }
}

/// The summary as a plain-text table.
pub fn table(s: &Summary) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>9} {:>9} {:>8} {:>7} {:>6} {:>6} | dropped: {:>8} {:>8} {:>6} | skipped tracks: {:>5} {:>4}",
        "recording",
        "rows",
        "vehicles",
        "train",
        "val",
        "test",
        "history",
        "future",
        "block",
        "short",
        "gaps"
    );
    let mut line = |name: String,
                    rows,
                    vehicles,
                    w: &trajrisk_data::prepare::SplitCounts,
                    d: &trajrisk_data::samples::DropCounts,
                    k: &trajrisk_data::prepare::SkippedTracks| {
        let _ = writeln!(
            out,
            "{name:>9} {rows:>9} {vehicles:>8} {:>7} {:>6} {:>6} |          {:>8} {:>8} {:>6} |                 {:>5} {:>4}",
            w.train,
            w.val,
            w.test,
            d.incomplete_history,
            d.incomplete_future,
            d.crosses_split_block,
            k.too_short,
            k.with_gaps
        );
    };
    for r in &s.recordings {
        line(
            r.recording_id.to_string(),
            r.rows,
            r.vehicles,
            &r.windows,
            &r.dropped,
            &r.skipped_tracks,
        );
    }
    line(
        "total".to_owned(),
        s.rows,
        s.vehicles,
        &s.windows,
        &s.dropped,
        &s.skipped_tracks,
    );
    out
}
