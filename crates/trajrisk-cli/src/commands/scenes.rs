//! `trajrisk scenes`: typical car-following and cut-in scenes in recordings.

use anyhow::{Context, Result};
use serde_json::json;
use trajrisk::config::RunFile;
use trajrisk_cli::report::scenes_table;
use trajrisk_data::events::{EventConfig, find_events};
use trajrisk_data::prepare::{NoProgress, read_recordings};

use crate::cli::ScenesArgs;

pub fn run(args: &ScenesArgs) -> Result<()> {
    let config = RunFile::load(args.config.as_deref())?.data().clone();
    let kind = args.kind.kind();
    let (units, _) = read_recordings(
        args.format.format(),
        &args.input,
        &config,
        &NoProgress,
        false,
    )
    .context("reading recordings")?;
    let mut scenes = Vec::new();
    for u in &units {
        let proto = u.protocol(&config)?;
        let mut found = find_events(&u.recording, &proto, kind, &EventConfig::default());
        found.truncate(args.max);
        scenes.extend(found);
    }
    if args.json {
        let list: Vec<_> = scenes
            .iter()
            .map(|s| {
                json!({
                    "recording": s.recording,
                    "ego_id": s.ego_id,
                    "frame": s.frame,
                    "kind": s.kind,
                    "other_id": s.other_id,
                    "gap_m": s.gap_m,
                    "dv_mps": s.dv_mps,
                })
            })
            .collect();
        println!("{}", json!({ "scenes": list }));
    } else {
        print!("{}", scenes_table(&scenes)?);
    }
    Ok(())
}
