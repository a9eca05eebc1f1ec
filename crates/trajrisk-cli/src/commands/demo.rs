//! `trajrisk demo`: the main job end to end on the embedded sample recording, with no
//! downloads: prepare the sample cache, score the baselines, write a report.

use std::path::Path;

use anyhow::{Context, Result};
use trajrisk_data::DataConfig;
use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::prepare::{Format, prepare};

use crate::cli::DemoArgs;
use crate::commands::baseline::metrics_table;
use crate::progress::Bar;

/// The embedded sample: the first 5 minutes of the simulated highD-format recording 01
/// (provenance in `testdata/README.md`).
const SAMPLE: [(&str, &[u8]); 3] = [
    (
        "01_recordingMeta.csv",
        include_bytes!("../../../../testdata/highd-sample/01_recordingMeta.csv"),
    ),
    (
        "01_tracksMeta.csv",
        include_bytes!("../../../../testdata/highd-sample/01_tracksMeta.csv"),
    ),
    (
        "01_tracks.csv.gz",
        include_bytes!("../../../../testdata/highd-sample/01_tracks.csv.gz"),
    ),
];

/// Writes the embedded sample recording into `dir`.
pub fn write_sample(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, bytes) in SAMPLE {
        let path = dir.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let input = args.out.join("input");
    let cache_dir = args.out.join("cache");
    write_sample(&input)?;
    eprintln!(
        "demo: embedded highD-format sample written to {}",
        input.display()
    );

    let config = DataConfig::default();
    let bar = Bar::new(false);
    let summary = prepare(Format::Highd, &[input], &cache_dir, &config, &bar);
    bar.finish();
    let summary = summary.context("preparing the embedded sample")?;
    let prepare_table = crate::commands::prepare::table(&summary);
    print!("{prepare_table}");

    let cache = SampleCache::open(&cache_dir)?;
    let mut report = String::from("# trajrisk demo\n\n");
    report.push_str(
        "Data: the embedded sample (first 5 minutes of the simulated highD-format recording 01, \
         see `testdata/README.md`), prepared with the paper's protocol (3 s history, 5 s future, \
         0.2 s steps, t0 every 1 s) and the default leak-free time-block split.\n\n",
    );
    report.push_str("## Samples\n\n```\n");
    report.push_str(&prepare_table);
    report.push_str("```\n\n## Baselines on the test split (RMSE in metres)\n\n```\n");
    for (baseline, name) in [(Baseline::Cv, "cv"), (Baseline::Ca, "ca")] {
        let m = score(&cache, baseline, Some(trajrisk_data::Split::Test))?;
        let t = metrics_table(name, &m);
        print!("{t}");
        report.push_str(&t);
    }
    report.push_str("```\n");
    let path = args.out.join("report.md");
    std::fs::write(&path, report).with_context(|| format!("writing {}", path.display()))?;
    println!("report: {}", path.display());
    Ok(())
}
