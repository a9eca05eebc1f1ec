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

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;
use trajrisk_core::HorizonMetrics;
use trajrisk_data::Split;
use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_model::config::{Channels, FeatureSet, ModelConfig, RunConfig, TrainConfig};
use trajrisk_model::model::LossKind;
use trajrisk_model::predictor::Predictor;
use trajrisk_model::train::{self, EpochMetrics, Progress, TrainData, TrainOptions};

use super::train::{sample_arrays, with_threads};
use crate::cli::{ExperimentArgs, ExperimentKind};
use crate::plot::{Curve, LineFigure, LinePanel, line_plots_png, line_plots_svg};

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

/// Prints one line per finished epoch on stderr.
struct EpochLog {
    name: String,
    quiet: bool,
}

impl Progress for EpochLog {
    fn epoch_end(&mut self, m: &EpochMetrics) {
        if self.quiet {
            return;
        }
        eprintln!("{}: {}", self.name, super::train::epoch_line(m));
    }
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
    let base = RunConfig {
        model: crate::config::load_table::<ModelConfig>(args.config.as_deref(), "model")?,
        train: crate::config::load_table::<TrainConfig>(args.config.as_deref(), "train")?,
    };
    let variants = variants(args.kind, &base);

    let cache = SampleCache::open(data_dir)
        .with_context(|| format!("opening sample cache {}", data_dir.display()))?;
    let arrays = sample_arrays(&cache)?;
    let data = TrainData {
        arrays,
        train: cache.indices(Some(Split::Train))?,
        val: cache.indices(Some(Split::Val))?,
    };
    let eval_dir = args.eval_data.as_ref().unwrap_or(data_dir);
    let eval_cache = SampleCache::open(eval_dir)
        .with_context(|| format!("opening sample cache {}", eval_dir.display()))?;
    let eval_arrays = sample_arrays(&eval_cache)?;
    let split = super::baseline::split_of(args.split);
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
            let options = TrainOptions {
                resume: run.join(train::files::CHECKPOINT).exists(),
                abort_after_steps: None,
            };
            let mut log = EpochLog {
                name: format!("{} seed {}", variant.key, config.train.seed),
                quiet: args.quiet,
            };
            let summary = with_threads(args.threads, || {
                train::train(&run, &config, &data, &options, &mut log)
            })?
            .with_context(|| format!("training into {}", run.display()))?;
            write_learning_curve(&run)?;
            let metrics = with_threads(args.threads, || -> Result<_> {
                let mut predictor = Predictor::load(&run, 256)
                    .with_context(|| format!("loading run {}", run.display()))?;
                Ok(predictor.evaluate(&eval_arrays, &eval_indices)?)
            })??;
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
    let table = table(args.kind, &variants, &results, &cv, &ca);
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
    write_horizon_plot(&args.out, args.kind, &variants, &results, &cv, &ca)?;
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

fn cells(values: &[f64], digits: usize) -> Vec<String> {
    values.iter().map(|v| format!("{v:.digits$}")).collect()
}

/// Mean and sample standard deviation per horizon (standard deviation 0 for one run).
fn mean_sd(runs: &[&HorizonMetrics]) -> (Vec<f64>, Vec<f64>) {
    let horizons = runs.first().map_or(0, |m| m.rmse_m.len());
    let n = runs.len() as f64;
    (0..horizons)
        .map(|k| {
            let mean = runs.iter().map(|m| m.rmse_m[k]).sum::<f64>() / n;
            let var = if runs.len() > 1 {
                runs.iter()
                    .map(|m| (m.rmse_m[k] - mean).powi(2))
                    .sum::<f64>()
                    / (n - 1.0)
            } else {
                0.0
            };
            (mean, var.sqrt())
        })
        .unzip()
}

fn runs_of<'a>(results: &'a [RunResult], key: &str) -> Vec<&'a HorizonMetrics> {
    results
        .iter()
        .filter(|r| r.variant == key)
        .map(|r| &r.metrics)
        .collect()
}

/// The Markdown table: one row per variant, then CV and CA; RMSE per horizon and the 5 s ratio
/// to CV.
fn table(
    kind: ExperimentKind,
    variants: &[Variant],
    results: &[RunResult],
    cv: &HorizonMetrics,
    ca: &HorizonMetrics,
) -> String {
    let mut out = String::new();
    let heads: Vec<String> = cv.horizons_s.iter().map(|h| format!("{h} s")).collect();
    let features = kind == ExperimentKind::Features;
    let lead = if features {
        "| Input feature types | OV | SV |"
    } else {
        "| Models |"
    };
    let _ = writeln!(out, "{lead} {} | last / CV |", heads.join(" | "));
    let rule = "---|".repeat(heads.len() + 1 + if features { 3 } else { 1 });
    let _ = writeln!(out, "|{rule}");
    let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    let cv_last = last(&cv.rmse_m);
    for variant in variants {
        let runs = runs_of(results, &variant.key);
        if runs.is_empty() {
            continue;
        }
        let (mean, sd) = mean_sd(&runs);
        let values: Vec<String> = if runs.len() > 1 {
            mean.iter()
                .zip(&sd)
                .map(|(m, s)| format!("{m:.3} ± {s:.3}"))
                .collect()
        } else {
            cells(&mean, 3)
        };
        let lead = if features {
            let (ov, sv) = feature_columns(variant.config.model.features);
            format!("| {} | {ov} | {sv} |", variant.label)
        } else {
            format!("| {} |", variant.label)
        };
        let _ = writeln!(
            out,
            "{lead} {} | {:.2} |",
            values.join(" | "),
            last(&mean) / cv_last
        );
    }
    let empty = if features { " | |" } else { "" };
    for (name, m) in [("Constant velocity", cv), ("Constant acceleration", ca)] {
        let _ = writeln!(
            out,
            "| {name}{empty} | {} | {:.2} |",
            cells(&m.rmse_m, 3).join(" | "),
            last(&m.rmse_m) / cv_last
        );
    }
    out
}

fn write_horizon_plot(
    out: &Path,
    kind: ExperimentKind,
    variants: &[Variant],
    results: &[RunResult],
    cv: &HorizonMetrics,
    ca: &HorizonMetrics,
) -> Result<()> {
    // (label, points, is a baseline)
    type Series = (String, Vec<(f64, f64)>, bool);
    let series: Vec<Series> = variants
        .iter()
        .filter_map(|v| {
            let runs = runs_of(results, &v.key);
            if runs.is_empty() {
                return None;
            }
            let (mean, _) = mean_sd(&runs);
            let points = cv.horizons_s.iter().copied().zip(mean).collect();
            Some((v.label.clone(), points, false))
        })
        .chain([cv, ca].into_iter().zip(["CV", "CA"]).map(|(m, name)| {
            let points = m
                .horizons_s
                .iter()
                .copied()
                .zip(m.rmse_m.iter().copied())
                .collect();
            (name.to_owned(), points, true)
        }))
        .collect();
    let figure = LineFigure {
        title: title(kind).trim_start_matches("## ").to_owned(),
        panels: vec![LinePanel {
            title: "RMSE over the prediction horizon".to_owned(),
            x_label: "horizon (s)".to_owned(),
            y_label: "RMSE (m)".to_owned(),
            curves: series
                .iter()
                .map(|(label, points, reference)| Curve {
                    label: label.clone(),
                    points,
                    reference: *reference,
                })
                .collect(),
        }],
        panel_px: (760, 560),
    };
    line_plots_png(&out.join("rmse_over_horizon.png"), &figure)?;
    line_plots_svg(&out.join("rmse_over_horizon.svg"), &figure)
}

/// Writes `learning_curve.{png,svg}` into `run` from its `metrics.jsonl`: train and validation
/// loss per epoch, one panel per loss (RMSE pre-training, then NLL). Returns the PNG's path.
pub fn write_learning_curve(run: &Path) -> Result<PathBuf> {
    let path = run.join(train::files::METRICS);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut epochs = Vec::new();
    for (line_no, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let m: EpochMetrics = serde_json::from_str(line)
            .with_context(|| format!("{}: line {}", path.display(), line_no + 1))?;
        epochs.push(m);
    }
    if epochs.is_empty() {
        bail!("{} holds no finished epoch", path.display());
    }
    let mut panels_points = Vec::new();
    for (phase, name) in [
        (LossKind::Rmse, "RMSE loss (scaled targets)"),
        (LossKind::Nll, "NLL loss (scaled targets)"),
    ] {
        let of_phase: Vec<&EpochMetrics> = epochs.iter().filter(|m| m.phase == phase).collect();
        if of_phase.is_empty() {
            continue;
        }
        let train: Vec<(f64, f64)> = of_phase
            .iter()
            .map(|m| (m.epoch as f64, m.train_loss))
            .collect();
        let val: Vec<(f64, f64)> = of_phase
            .iter()
            .map(|m| (m.epoch as f64, m.val_loss))
            .collect();
        panels_points.push((format!("{phase:?} phase"), name, train, val));
    }
    let figure = LineFigure {
        title: format!("Learning curve: {}", run.display()),
        panels: panels_points
            .iter()
            .map(|(title, y_label, train, val)| LinePanel {
                title: title.clone(),
                x_label: "epoch".to_owned(),
                y_label: (*y_label).to_owned(),
                curves: vec![
                    Curve {
                        label: "train".to_owned(),
                        points: train,
                        reference: false,
                    },
                    Curve {
                        label: "validation".to_owned(),
                        points: val,
                        reference: false,
                    },
                ],
            })
            .collect(),
        panel_px: (560, 420),
    };
    let png = run.join("learning_curve.png");
    line_plots_png(&png, &figure)?;
    line_plots_svg(&run.join("learning_curve.svg"), &figure)?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metrics(rmse: &[f64]) -> HorizonMetrics {
        HorizonMetrics {
            samples: 1,
            horizons_s: (1..=rmse.len()).map(|h| h as f64).collect(),
            rmse_m: rmse.to_vec(),
            nll: None,
            ade_m: 0.0,
            fde_m: 0.0,
        }
    }

    #[test]
    fn mean_and_sample_sd_per_horizon() {
        let (a, b) = (metrics(&[1.0, 2.0]), metrics(&[3.0, 2.0]));
        let (mean, sd) = mean_sd(&[&a, &b]);
        assert_eq!(mean, vec![2.0, 2.0]);
        assert!((sd[0] - 2.0f64.sqrt()).abs() < 1e-12 && sd[1] == 0.0);
        let (_, sd_one) = mean_sd(&[&a]);
        assert_eq!(sd_one, vec![0.0, 0.0]);
    }

    #[test]
    fn table_rows_and_ratio_to_cv() {
        let base = RunConfig::default();
        let vs = variants(ExperimentKind::Ablation, &base);
        assert_eq!(vs.len(), 4);
        let results = vec![RunResult {
            variant: vs[3].key.clone(),
            seed: 0,
            run: PathBuf::new(),
            epochs: 1,
            metrics: metrics(&[0.5, 1.0]),
        }];
        let t = table(
            ExperimentKind::Ablation,
            &vs,
            &results,
            &metrics(&[1.0, 2.0]),
            &metrics(&[1.5, 4.0]),
        );
        let lines: Vec<&str> = t.lines().collect();
        // Header, rule, the one variant with runs, CV, CA.
        assert_eq!(lines.len(), 5, "{t}");
        assert_eq!(
            lines[2],
            "| Channel 1 + Channel 2 + Channel 3 | 0.500 | 1.000 | 0.50 |"
        );
        assert_eq!(lines[3], "| Constant velocity | 1.000 | 2.000 | 1.00 |");
        assert_eq!(lines[4], "| Constant acceleration | 1.500 | 4.000 | 2.00 |");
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
