//! `trajrisk experiment`: the paper's channel ablation (Table II) and input-feature study
//! (Table III, Fig. 6), trained and scored with the same seeds and budget, with the
//! constant-velocity and constant-acceleration baselines on the same windows; and the
//! learning-curve plot of any run directory.
//!
//! Layout of `--out` for `ablation` and `features`:
//! - `<variant>/seed-<s>/`: a run directory of `trajrisk train` plus `learning_curve.{png,svg}`;
//! - `<kind>.md`: the table (mean ± sample standard deviation over seeds when there are
//!   several), the baselines as extra rows, and the command line that made it;
//! - `<kind>.json`: every run's metrics and the baselines';
//! - `rmse_over_horizon.{png,svg}`: RMSE over the horizon per variant (Fig. 6 for `features`).
//!
//! A variant whose run directory already holds a checkpoint is resumed (a finished one is only
//! scored again), so an interrupted experiment continues where it stopped.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use trajrisk::config::RunFile;
use trajrisk::progress::EpochLog;
use trajrisk::runs::{self, ModelSource, evaluate, open_cache, sample_arrays, train_data};
use trajrisk_cli::figures::{write_horizon_plot, write_learning_curve};
use trajrisk_cli::report::{ExperimentRow, cells, experiment_table, mean_sd};
use trajrisk_core::HorizonMetrics;
use trajrisk_data::Split;
use trajrisk_data::baseline::{Baseline, score};
use trajrisk_model::config::{Channels, FeatureSet, ModelConfig, RunConfig};
use trajrisk_model::train;

use crate::cli::{ExperimentArgs, ExperimentKind};

/// One trained configuration of an experiment.
#[derive(Debug, Clone)]
struct Variant {
    /// Directory name.
    key: String,
    /// Row label in the table.
    label: String,
    config: RunConfig,
}

/// What `<kind>.json` records per run.
#[derive(Debug, Serialize)]
struct RunResult {
    variant: String,
    seed: u64,
    run: PathBuf,
    epochs: usize,
    metrics: HorizonMetrics,
}

pub fn run(args: &ExperimentArgs) -> Result<()> {
    if args.kind == ExperimentKind::Curve {
        let written = write_learning_curve(&args.out)?;
        eprintln!("wrote {}", written.display());
        return Ok(());
    }
    let Some(data_dir) = &args.data else {
        bail!("`trajrisk experiment {:?}` needs --data", args.kind);
    };
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let file = RunFile::load(args.config.as_deref())?;
    let cache = open_cache(data_dir)?;
    let base = file.run_config(cache.protocol());
    let variants = variants(args.kind, &base);
    let data = train_data(&cache)?;
    let eval_dir = args.eval_data.as_ref().unwrap_or(data_dir);
    let eval_cache = open_cache(eval_dir)?;
    // Fail before training, not after: the runs will be trained on the training cache's
    // time protocol and would refuse an evaluation cache of another.
    base.model
        .protocol()
        .check_data(&eval_cache.protocol())
        .with_context(|| format!("--eval-data {} cannot score these runs", eval_dir.display()))?;
    let eval_arrays = sample_arrays(&eval_cache)?;
    let split = args.split.split();
    let eval_indices = eval_cache.indices(split)?;
    if eval_indices.is_empty() {
        bail!(
            "no {} samples in {} to score",
            split.map_or("", Split::name),
            eval_dir.display()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;

    let mut results = Vec::new();
    for variant in &variants {
        for s in 0..args.seeds as u64 {
            let mut config = variant.config.clone();
            config.train.seed = base.train.seed + s;
            let run = args
                .out
                .join(&variant.key)
                .join(format!("seed-{}", config.train.seed));
            let resume = run.join(train::files::CHECKPOINT).exists();
            let mut log = EpochLog {
                name: format!("{} seed {}", variant.key, config.train.seed),
                quiet: args.quiet,
            };
            let summary = runs::train(&run, &config, &data, resume, args.threads, &mut log)?;
            write_learning_curve(&run)?;
            let model = ModelSource::Run(run.clone());
            let metrics = evaluate(&model, &eval_arrays, &eval_indices, args.threads)?;
            eprintln!(
                "{} seed {}: RMSE [{}] m",
                variant.key,
                config.train.seed,
                cells(&metrics.rmse_m, 2).join(", ")
            );
            results.push(RunResult {
                variant: variant.key.clone(),
                seed: config.train.seed,
                run,
                epochs: summary.epochs,
                metrics,
            });
        }
    }
    let cv = score(&eval_cache, Baseline::Cv, split)?;
    let ca = score(&eval_cache, Baseline::Ca, split)?;

    let kind = kind_name(args.kind);
    let scored_on = format!(
        "{} split of {} ({} windows)",
        split.map_or("all", Split::name),
        eval_dir.display(),
        eval_indices.len()
    );
    let command: Vec<String> = std::env::args().collect();
    let rows = rows(args.kind, &variants, &results);
    let table = experiment_table(args.kind == ExperimentKind::Features, &rows, &cv, &ca);
    let markdown = format!(
        "{}\n\nScored on the {scored_on}; trained on {} ({} training, {} validation windows). \
         RMSE in m; with several seeds, mean ± sample standard deviation over the seeds ({}).\n\n\
         {table}\nMade by `{}`.\n",
        title(args.kind),
        data_dir.display(),
        data.train.len(),
        data.val.len(),
        args.seeds,
        command.join(" ")
    );
    let md_path = args.out.join(format!("{kind}.md"));
    std::fs::write(&md_path, &markdown)
        .with_context(|| format!("writing {}", md_path.display()))?;
    let json_path = args.out.join(format!("{kind}.json"));
    let json = serde_json::json!({
        "kind": kind,
        "scored_on": scored_on,
        "runs": results,
        "cv": cv,
        "ca": ca,
    });
    std::fs::write(&json_path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    let curves: Vec<(String, Vec<f64>)> = rows
        .iter()
        .filter(|r| !r.runs.is_empty())
        .map(|r| (r.label.clone(), mean_sd(&r.runs).0))
        .collect();
    let plot_title = title(args.kind).trim_start_matches("## ");
    write_horizon_plot(&args.out, plot_title, &curves, &cv, &ca)?;
    print!("{markdown}");
    Ok(())
}

fn kind_name(kind: ExperimentKind) -> &'static str {
    match kind {
        ExperimentKind::Ablation => "ablation",
        ExperimentKind::Features => "features",
        ExperimentKind::Curve => "curve",
    }
}

fn title(kind: ExperimentKind) -> &'static str {
    match kind {
        ExperimentKind::Ablation => "## Channel ablation (layout of Table II)",
        ExperimentKind::Features => "## Input feature types (layout of Table III, Fig. 6)",
        ExperimentKind::Curve => "## Learning curve",
    }
}

/// The experiment's variants: the base configuration with the channels or the features set.
fn variants(kind: ExperimentKind, base: &RunConfig) -> Vec<Variant> {
    let with = |f: &dyn Fn(&mut ModelConfig)| {
        let mut c = base.clone();
        f(&mut c.model);
        c
    };
    match kind {
        ExperimentKind::Ablation => [
            (Channels::One, "1", "Channel 1"),
            (Channels::OneTwo, "1+2", "Channel 1 + Channel 2"),
            (Channels::OneThree, "1+3", "Channel 1 + Channel 3"),
            (Channels::All, "1+2+3", "Channel 1 + Channel 2 + Channel 3"),
        ]
        .into_iter()
        .map(|(channels, key, label)| Variant {
            key: format!("channels-{key}"),
            label: label.to_owned(),
            config: with(&|m| m.channels = channels),
        })
        .collect(),
        ExperimentKind::Features => FeatureSet::ALL
            .into_iter()
            .map(|features| Variant {
                key: feature_key(features).to_owned(),
                label: feature_label(features).to_owned(),
                config: with(&|m| m.features = features),
            })
            .collect(),
        ExperimentKind::Curve => Vec::new(),
    }
}

fn feature_key(f: FeatureSet) -> &'static str {
    match f {
        FeatureSet::Pos => "pos",
        FeatureSet::PosRel => "pos_rel",
        FeatureSet::PosVel => "pos_vel",
        FeatureSet::PosVelRel => "pos_vel_rel",
        FeatureSet::PosVelAcc => "pos_vel_acc",
        FeatureSet::PosVelAccRel => "pos_vel_acc_rel",
    }
}

fn feature_label(f: FeatureSet) -> &'static str {
    match f {
        FeatureSet::Pos => "Position, absolute",
        FeatureSet::PosRel => "Position, absolute and relative",
        FeatureSet::PosVel => "Position and velocity, absolute",
        FeatureSet::PosVelRel => "Position and velocity, absolute and relative",
        FeatureSet::PosVelAcc => "Position, velocity and acceleration, absolute",
        FeatureSet::PosVelAccRel => "Position, velocity and acceleration, absolute and relative",
    }
}

/// The OV and SV feature names of a feature set, as in Table III.
fn feature_columns(f: FeatureSet) -> (String, String) {
    const OV: [&str; 6] = ["x", "y", "vx", "vy", "ax", "ay"];
    const SV: [&str; 12] = [
        "x", "y", "vx", "vy", "ax", "ay", "Δx", "Δy", "Δvx", "Δvy", "Δax", "Δay",
    ];
    let names = |cols: &[usize], table: &[&str]| {
        cols.iter()
            .map(|&c| table.get(c).copied().unwrap_or("?"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    (names(f.ov_columns(), &OV), names(f.sv_columns(), &SV))
}

fn runs_of<'a>(results: &'a [RunResult], key: &str) -> Vec<&'a HorizonMetrics> {
    results
        .iter()
        .filter(|r| r.variant == key)
        .map(|r| &r.metrics)
        .collect()
}

/// The table rows of the variants: label, feature columns (feature study) and runs.
fn rows<'a>(
    kind: ExperimentKind,
    variants: &[Variant],
    results: &'a [RunResult],
) -> Vec<ExperimentRow<'a>> {
    variants
        .iter()
        .map(|v| ExperimentRow {
            label: v.label.clone(),
            features: (kind == ExperimentKind::Features)
                .then(|| feature_columns(v.config.model.features)),
            runs: runs_of(results, &v.key),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_follow_the_variants_and_their_runs() {
        let base = RunConfig::default();
        let vs = variants(ExperimentKind::Ablation, &base);
        assert_eq!(vs.len(), 4);
        let results = vec![RunResult {
            variant: vs[3].key.clone(),
            seed: 0,
            run: PathBuf::new(),
            epochs: 1,
            metrics: HorizonMetrics {
                samples: 1,
                horizons_s: vec![1.0],
                rmse_m: vec![0.5],
                nll: None,
                coverage_1sigma: None,
                coverage_2sigma: None,
                coverage_1sigma_x: None,
                coverage_1sigma_y: None,
                ade_m: 0.0,
                fde_m: 0.0,
                modes: None,
            },
        }];
        let rows = rows(ExperimentKind::Ablation, &vs, &results);
        assert_eq!(rows.len(), 4);
        assert_eq!(rows[3].label, "Channel 1 + Channel 2 + Channel 3");
        assert_eq!(rows[3].runs.len(), 1);
        assert!(
            rows[..3]
                .iter()
                .all(|r| r.runs.is_empty() && r.features.is_none())
        );
    }

    #[test]
    fn feature_columns_follow_table_iii() {
        let (ov, sv) = feature_columns(FeatureSet::PosRel);
        assert_eq!(ov, "x, y");
        assert_eq!(sv, "x, y, Δx, Δy");
        assert_eq!(
            variants(ExperimentKind::Features, &RunConfig::default()).len(),
            6
        );
    }
}
