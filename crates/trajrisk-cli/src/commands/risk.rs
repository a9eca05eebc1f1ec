//! `trajrisk risk`: assess every ego candidate of a scene file (paper section V).

use std::fs;
use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use trajrisk_core::scene::Scene;
use trajrisk_risk::{Assessment, Lateral, RiskConfig, assess};

use trajrisk::config::RunFile;
use trajrisk::decision::DecisionJson;
use trajrisk::view::CandidateJson;
use trajrisk_cli::figures::write_risk_maps;
use trajrisk_cli::report::risk_summary;

use crate::cli::RiskArgs;

/// Runs the command.
pub fn run(args: &RiskArgs) -> Result<()> {
    let scene = read_scene(&args.scene)?;
    let config = RunFile::load(args.config.as_deref())?.risk().clone();
    let result =
        assess(&scene, &config).with_context(|| format!("assessing {}", args.scene.display()))?;
    let summary = Summary::new(&result, &config);
    if let Some(dir) = &args.out {
        write_outputs(dir, &args.scene, &scene, &config, &result, &summary)?;
    }
    // Written with `?` rather than `println!`, so that a closed pipe is an error, not a panic.
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&summary)?)?;
    } else {
        write!(out, "{}", risk_summary(&args.scene, &scene, &result))?;
        if let Some(dir) = &args.out {
            writeln!(out, "wrote {}", dir.display())?;
        }
    }
    Ok(())
}

/// Reads and validates a scene; errors name the file, the field and (for JSON errors) the
/// line and column.
fn read_scene(path: &Path) -> Result<Scene> {
    let text =
        fs::read_to_string(path).with_context(|| format!("reading scene {}", path.display()))?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        // The path is "." at the top level and "?" where the parser lost track of it.
        if field == "." || field.starts_with('?') {
            anyhow::anyhow!("{}: {inner}", path.display())
        } else {
            anyhow::anyhow!("{}: {field}: {inner}", path.display())
        }
    })?;
    scene
        .validate()
        .with_context(|| format!("{}: invalid scene", path.display()))?;
    Ok(scene)
}

/// The `--json` object.
#[derive(Debug, Serialize)]
struct Summary {
    candidates: Vec<CandidateJson>,
    #[serde(flatten)]
    decision: DecisionJson,
}

impl Summary {
    fn new(result: &Assessment, config: &RiskConfig) -> Self {
        Self {
            candidates: CandidateJson::all(result, None),
            decision: DecisionJson::new(result, config),
        }
    }
}

/// The result file of `--out`: the `--json` object plus the maps, grids and resolved config.
#[derive(Debug, Serialize)]
struct ResultFile<'a> {
    scene: String,
    config: &'a RiskConfig,
    time_s: &'a [f64],
    accel_mps2: &'a [f64],
    maps: Vec<MapJson>,
    #[serde(flatten)]
    summary: &'a Summary,
}

#[derive(Debug, Serialize)]
struct MapJson {
    lateral: Lateral,
    target_y_m: f64,
    /// `risk[a][t]`: Risk(t) of eq. 21 for a_x index `a` and time index `t`.
    risk: Vec<Vec<f64>>,
}

fn write_outputs(
    dir: &Path,
    scene_path: &Path,
    scene: &Scene,
    config: &RiskConfig,
    result: &Assessment,
    summary: &Summary,
) -> Result<()> {
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let n_times = result.time_s.len();
    let file = ResultFile {
        scene: scene_path.display().to_string(),
        config,
        time_s: &result.time_s,
        accel_mps2: &result.accel_mps2,
        maps: result
            .maps
            .iter()
            .map(|m| MapJson {
                lateral: m.lateral,
                target_y_m: m.target_y_m,
                risk: m.risk.chunks(n_times).map(<[f64]>::to_vec).collect(),
            })
            .collect(),
        summary,
    };
    let json_path = dir.join("risk.json");
    fs::write(&json_path, serde_json::to_string_pretty(&file)?)
        .with_context(|| format!("writing {}", json_path.display()))?;

    let name = scene_path
        .file_stem()
        .map_or_else(|| "scene".to_owned(), |s| s.to_string_lossy().into_owned());
    write_risk_maps(dir, &name, scene, result, config)
}
