//! `trajrisk scenes`: typical car-following and cut-in scenes in recordings.

use anyhow::{Context, Result};
use serde_json::json;
use trajrisk_data::DataConfig;
use trajrisk_data::prepare::{NoProgress, read_recordings};
use trajrisk_data::scenes::{SceneConfig, SceneKind, find_scenes};

use crate::cli::{SceneKindArg, ScenesArgs};
use crate::commands::prepare::format_of;
use crate::config::load_table;

pub fn run(args: &ScenesArgs) -> Result<()> {
    let config: DataConfig = load_table(args.config.as_deref(), "data")?;
    let kind = match args.kind {
        SceneKindArg::CarFollowing => SceneKind::CarFollowing,
        SceneKindArg::CutIn => SceneKind::CutIn,
    };
    let (units, _) = read_recordings(
        format_of(args.format),
        &args.input,
        &config,
        &NoProgress,
        false,
    )
    .context("reading recordings")?;
    let mut scenes = Vec::new();
    for u in &units {
        let proto = config.protocol(u.recording.frame_rate_hz)?;
        let mut found = find_scenes(&u.recording, &proto, kind, &SceneConfig::default());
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
        println!(
            "{:>9} {:>7} {:>8} {:<14} {:>8} {:>7} {:>8}",
            "recording", "ego_id", "frame", "kind", "other_id", "gap_m", "dv_mps"
        );
        for s in &scenes {
            let kind = serde_json::to_value(s.kind)?;
            println!(
                "{:>9} {:>7} {:>8} {:<14} {:>8} {:>7.1} {:>8.2}",
                s.recording,
                s.ego_id,
                s.frame,
                kind.as_str().unwrap_or_default(),
                s.other_id,
                s.gap_m,
                s.dv_mps
            );
        }
        if scenes.is_empty() {
            println!("no scene of this kind found");
        }
    }
    Ok(())
}
