//! `trajrisk demo`: the whole system end to end on the embedded sample recording, with no
//! downloads: prepare the sample cache, train a model for a short budget, evaluate it and the
//! shipped model against constant velocity and constant acceleration, find a car-following and
//! a cut-in scene, assess both, and write `report.md` and a self-contained `report.html`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use trajrisk::progress::Bar;
use trajrisk::replay::{ReplayOptions, replay};
use trajrisk::runs::{ModelSource, evaluate_run, open_cache, train_on_cache};
use trajrisk_cli::assessment::{Assessor, RecordedInstant, assess_to_files};
use trajrisk_cli::figures::write_reliability_diagram;
use trajrisk_cli::report::{MetricsRow, html, metrics_markdown, prepare_table, replay_report};
use trajrisk_data::DataConfig;
use trajrisk_data::baseline::{Baseline, score};
use trajrisk_data::cache::SampleCache;
use trajrisk_data::events::{EventConfig, EventKind, find_events};
use trajrisk_data::prepare::{Format, prepare};
use trajrisk_data::samples::FrameIndex;
use trajrisk_model::config::{ModelConfig, RunConfig, TargetMode, TrainConfig};
use trajrisk_risk::RiskConfig;

use crate::cli::DemoArgs;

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

/// The demo's short training: the paper's network predicting the residual from a
/// constant-velocity extrapolation (see the shipped model's README for why), a few epochs.
fn demo_run_config() -> RunConfig {
    RunConfig {
        model: ModelConfig {
            target: TargetMode::CvResidual,
            ..ModelConfig::default()
        },
        train: TrainConfig {
            rmse_epochs: 4,
            nll_epochs: 6,
            patience: 2,
            ..TrainConfig::default()
        },
        data: None,
    }
}

/// The directory name under `models/` of the shipped model (its label without the prefix).
fn shipped_name(model: &ModelSource) -> String {
    let label = model.label();
    label
        .strip_prefix("models/")
        .map_or(label.clone(), str::to_owned)
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let started = Instant::now();
    let out = &args.out;
    let input = out.join("input");
    write_sample(&input)?;
    eprintln!(
        "demo: embedded highD-format sample written to {}",
        input.display()
    );
    let mut md = String::from("# trajrisk demo\n\n");
    md.push_str(
        "Data: the embedded sample (the first 5 minutes of the simulated highD-format recording \
         01, SUMO traffic, not real highD; see testdata/README.md), prepared with the paper's \
         protocol (3 s history, 5 s future, 0.2 s steps, t0 every 1 s for validation and test, \
         every 0.2 s for training) and the default leak-free time-block split.\n\n",
    );
    let cache = samples(&input, &out.join("cache"), &mut md)?;
    // The shipped model is embedded in the binary, so it is always there.
    let shipped = ModelSource::from_arg(None);
    let run_dir = out.join("run");
    let trained = train_here(&cache, &run_dir)?;
    test_table(&cache, &run_dir, &trained, &shipped, &mut md)?;
    let (units, _) = trajrisk_data::prepare::read_recordings(
        Format::Highd,
        &[input],
        &DataConfig::default(),
        &trajrisk_data::prepare::NoProgress,
        false,
    )?;
    let mut with = Shipped {
        predictor: shipped.predictor(64)?,
        label: shipped.label(),
        risk: RiskConfig::default(),
        out,
    };
    scenes(&units[0].recording, &mut with, &mut md)?;
    replayed(&units, &mut with, &mut md)?;
    md.push_str(&format!(
        "Demo finished in {:.0} s.\n",
        started.elapsed().as_secs_f64()
    ));
    let md_path = out.join("report.md");
    std::fs::write(&md_path, &md).with_context(|| format!("writing {}", md_path.display()))?;
    let html_path: PathBuf = out.join("report.html");
    std::fs::write(&html_path, html(&md, out))
        .with_context(|| format!("writing {}", html_path.display()))?;
    println!(
        "report: {} (and {})",
        html_path.display(),
        md_path.display()
    );
    Ok(())
}

/// Step 1, the samples: the cache of `input` in `cache_dir`, its table printed and added to `md`.
fn samples(input: &Path, cache_dir: &Path, md: &mut String) -> Result<SampleCache> {
    let config = DataConfig {
        train_stride_s: Some(0.2),
        ..DataConfig::default()
    };
    let bar = Bar::new(false);
    let summary = prepare(
        Format::Highd,
        std::slice::from_ref(&input.to_path_buf()),
        cache_dir,
        &config,
        &bar,
    );
    bar.finish();
    let summary = summary.context("preparing the embedded sample")?;
    let prepare_table = prepare_table(&summary);
    print!("{prepare_table}");
    md.push_str("## Samples\n\n```\n");
    md.push_str(&prepare_table);
    md.push_str("```\n\n");
    open_cache(cache_dir)
}

/// A model trained by the demo: its epochs and its training time.
struct Trained {
    epochs: usize,
    seconds: f64,
}

/// Step 2: a model trained on the cache into `run_dir`, for a short budget.
fn train_here(cache: &SampleCache, run_dir: &Path) -> Result<Trained> {
    // A demo run again starts its training afresh: the run directory of an earlier demo (it
    // holds a checkpoint) is replaced; anything else there is refused by `train`.
    if run_dir
        .join(trajrisk_model::train::files::CHECKPOINT)
        .is_file()
    {
        std::fs::remove_dir_all(run_dir)
            .with_context(|| format!("removing the previous demo run {}", run_dir.display()))?;
    }
    let run_config = demo_run_config();
    eprintln!(
        "demo: training for at most {} + {} epochs (under a minute on 2 cores)",
        run_config.train.rmse_epochs, run_config.train.nll_epochs
    );
    let t = Instant::now();
    let trained = train_on_cache(cache, run_dir, &run_config, false, None, None, false)?;
    Ok(Trained {
        epochs: trained.epochs,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// Step 3, the test-split table: baselines, the model trained here, the shipped model.
fn test_table(
    cache: &SampleCache,
    run_dir: &Path,
    trained: &Trained,
    shipped: &ModelSource,
    md: &mut String,
) -> Result<()> {
    let test = Some(trajrisk_data::Split::Test);
    let rows = vec![
        MetricsRow {
            name: "constant velocity".into(),
            metrics: score(cache, Baseline::Cv, test)?,
        },
        MetricsRow {
            name: "constant acceleration".into(),
            metrics: score(cache, Baseline::Ca, test)?,
        },
        MetricsRow {
            name: format!(
                "CSP-GAN-LSTM trained here ({} epochs, {:.0} s)",
                trained.epochs, trained.seconds
            ),
            metrics: evaluate_run(&ModelSource::Run(run_dir.to_path_buf()), cache, test, None)?,
        },
        MetricsRow {
            name: format!(
                "CSP-GAN-LSTM shipped ({}, never saw the sample)",
                shipped.label()
            ),
            metrics: evaluate_run(shipped, cache, test, None)?,
        },
    ];
    let table = metrics_markdown(&rows);
    println!("\nTest split, RMSE in metres:\n{table}");
    md.push_str("## Prediction on the test split (RMSE in metres)\n\n");
    md.push_str(&table);
    md.push_str(&format!(
        "\nEvery row is scored on the same {} test windows of the sample (t0 every 1 s in the \
         time blocks the split assigns to test), and none of them was fitted on those windows:\n\n\
         - constant velocity, constant acceleration: no training (the OV's state at t0 \
         extrapolated);\n\
         - trained here: trained on the sample's training blocks, early-stopped and calibrated \
         on its validation blocks (the split drops windows that cross a block border, so no \
         test window shares a frame with them);\n\
         - shipped: trained on the development recordings without the sample's frames \
         (highd-sim 01 from frame 7501 on, and 03, 04 and 05; see models/{}/README.md), so \
         the whole sample, its test split included, is traffic it never saw.\n\n",
        rows[0].metrics.samples,
        shipped_name(shipped)
    ));
    Ok(())
}

/// What steps 4 and 5 assess with: the shipped model, the default risk configuration, and
/// where their files go.
struct Shipped<'a> {
    predictor: trajrisk_model::predictor::Predictor,
    label: String,
    risk: RiskConfig,
    out: &'a Path,
}

impl Shipped<'_> {
    /// How the report names the model.
    fn note(&self) -> String {
        format!("the shipped model ({})", self.label)
    }
}

/// Step 4, the scenes: a car-following and a cut-in scene of `rec`, assessed with the shipped
/// model: figures and JSON in its `out`, a section each in `md`.
fn scenes(rec: &trajrisk_core::Recording, with: &mut Shipped<'_>, md: &mut String) -> Result<()> {
    let model_note = with.note();
    let proto = DataConfig::default().protocol(rec.frame_rate_hz)?;
    let index = FrameIndex::new(rec);
    md.push_str(&format!(
        "## Scenes\n\nPredictions by {model_note}; risk maps with the paper's Table IV parameters; \
         the third row of each figure is the uncertainty-aware expected risk (100 trajectories \
         per vehicle drawn from the predicted Gaussians) minus the mean-prediction risk.\n\n"
    ));
    for kind in [EventKind::CarFollowing, EventKind::CutIn] {
        let name = match kind {
            EventKind::CarFollowing => "car-following",
            EventKind::CutIn => "cut-in",
        };
        let Some(scene) = find_events(rec, &proto, kind, &EventConfig::default())
            .into_iter()
            .next()
        else {
            md.push_str(&format!("No {name} scene in the sample.\n\n"));
            continue;
        };
        let at = RecordedInstant {
            rec,
            index: &index,
            proto: &proto,
            ego_id: scene.ego_id,
            frame: scene.frame,
        };
        let assessor = Assessor {
            predictor: &mut with.predictor,
            model_label: &with.label,
            risk: &with.risk,
            samples: 100,
            seed: 7,
        };
        let o = assess_to_files(at, assessor, with.out)?;
        let png = o.stem.with_extension("png");
        let file = png
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let errors: Vec<String> = o
            .result
            .vehicles
            .iter()
            .filter_map(|v| {
                let (long, lat) = (v.max_long_error_m?, v.max_lat_error_m?);
                Some(format!("{}: {long:.2} / {lat:.2}", v.id))
            })
            .collect();
        println!(
            "{name}: ego {} at frame {} (other vehicle {}, gap {:.1} m): recommended {} at {:+.1} m/s²; figure {}",
            scene.ego_id,
            scene.frame,
            scene.other_id,
            scene.gap_m,
            o.recommended.lateral.as_str(),
            o.recommended.accel_mps2,
            png.display()
        );
        md.push_str(&format!(
            "### {name}: ego {} at frame {}\n\nThe {} vehicle is {} ({:.1} m gap). Recommended: {} at a_x = {:+.1} m/s² (max risk {:.3}; {}). Admissible (outlined on the maps): {}. Largest longitudinal / lateral prediction errors over the horizon per predicted vehicle (m): {}.\n\n![{name}]({file})\n\n",
            scene.ego_id,
            scene.frame,
            if kind == EventKind::CutIn { "cutting-in" } else { "leading" },
            scene.other_id,
            scene.gap_m,
            o.recommended.lateral.as_str(),
            o.recommended.accel_mps2,
            o.recommended.max_risk,
            o.decision.recommended.reason,
            if o.decision.optional.is_empty() {
                "none".to_owned()
            } else {
                o.decision
                    .optional
                    .iter()
                    .map(|b| format!(
                        "{} at {:+.1} to {:+.1} m/s²",
                        b.lateral.as_str(),
                        b.accel_min_mps2,
                        b.accel_max_mps2
                    ))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            errors.join("; ")
        ));
    }
    Ok(())
}

/// Step 5: the decisions replayed against the sample's recorded traffic: the reliability
/// diagram in its `out`, the tables printed and added to `md`.
fn replayed(
    units: &[trajrisk_data::read::ReadUnit],
    with: &mut Shipped<'_>,
    md: &mut String,
) -> Result<()> {
    let model_note = with.note();
    let options = ReplayOptions {
        every_s: 10.0,
        ..ReplayOptions::default()
    };
    let bar = Bar::new(false);
    let t = Instant::now();
    let replayed = replay(
        units,
        &DataConfig::default(),
        &mut with.predictor,
        &with.risk,
        &options,
        &bar,
    );
    bar.finish();
    let replayed = replayed.context("replaying the embedded sample")?;
    write_reliability_diagram(with.out, &replayed.summary)?;
    let report = replay_report(&replayed.summary, &with.label);
    print!("\n{report}");
    md.push_str(&format!(
        "## Decisions replayed against the recorded traffic\n\nEvery ego every {:.0} s with a full history and future ({:.0} s): assessed with {model_note} and {} draws per vehicle, then its recommended candidate checked against the other vehicles' recorded futures (`trajrisk replay`; open loop: the others react to the ego that really drove, so contacts from behind are partly artefacts of replaying).\n\n{report}\n![reliability](reliability.png)\n\n",
        options.every_s,
        t.elapsed().as_secs_f64(),
        options.samples,
    ));
    Ok(())
}
