//! Every figure the commands write: the scene figure of `assess` and the demo
//! ([`scene`], Figs. 8-11), the risk maps of `risk`, the RMSE over the horizon of an
//! experiment (Fig. 6) and the learning curve of a run. Drawing primitives live in
//! [`crate::plot`]; this module turns results into figures.

pub mod scene;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use trajrisk_core::HorizonMetrics;
use trajrisk_core::scene::Scene;
use trajrisk_model::model::LossKind;
use trajrisk_model::train::{self, EpochMetrics};
use trajrisk_risk::{Assessment, DecisionRule, Lateral, RiskConfig};

use crate::plot::{
    Curve, DecisionOverlay, HeatFigure, HeatPanel, LineFigure, LinePanel, heat_maps_png,
    heat_maps_svg, line_plots_png, line_plots_svg, risk_range,
};

/// The decision over map `m` of `result`: its admissible a_x intervals, the first contact of
/// each candidate, and the recommended a_x when the recommendation is on this map.
pub fn decision_overlay(result: &Assessment, m: usize) -> DecisionOverlay {
    let na = result.accel_mps2.len();
    let Some(map) = result.maps.get(m) else {
        return DecisionOverlay::default();
    };
    let rows = result.candidates.get(m * na..(m + 1) * na).unwrap_or(&[]);
    let rec = result.recommended();
    DecisionOverlay {
        admissible_mps2: result
            .optional
            .iter()
            .filter(|o| o.lateral == map.lateral)
            .map(|o| (o.accel_min_mps2, o.accel_max_mps2))
            .collect(),
        first_contact_s: rows.iter().map(|c| c.first_contact_s).collect(),
        recommended_mps2: (rec.lateral == map.lateral).then_some(rec.accel_mps2),
    }
}

/// The legend line of the decision overlay, naming the rule that made the admissible set
/// (`samples`: draws per vehicle, 0 without).
pub fn overlay_legend(config: &RiskConfig, samples: usize) -> String {
    let rule = match config.decision {
        DecisionRule::CollisionProbability => format!(
            "P(contact) <= {} over modes{}, no contact under the most probable prediction, {} risk within {} of the lowest",
            config.max_collision_probability,
            if samples > 0 {
                format!(" and {samples} draws")
            } else {
                String::new()
            },
            config.risk_criterion.name(),
            config.admissible_rise
        ),
        DecisionRule::MeanContact => format!(
            "no contact under the prediction, peak risk within {} of the lowest",
            config.admissible_rise
        ),
    };
    format!(
        "outlined: admissible a_x ({rule}); hatched: not admissible; ×: first contact; ◀: recommended"
    )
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

/// Writes `rmse_over_horizon.{png,svg}` into `out`: the mean RMSE over the horizon of each
/// variant (`(label, mean RMSE per horizon of cv)`), and CV and CA as reference curves.
pub fn write_horizon_plot(
    out: &Path,
    title: &str,
    variants: &[(String, Vec<f64>)],
    cv: &HorizonMetrics,
    ca: &HorizonMetrics,
) -> Result<()> {
    // (label, points, is a baseline)
    type Series = (String, Vec<(f64, f64)>, bool);
    let series: Vec<Series> = variants
        .iter()
        .map(|(label, mean)| {
            let points = cv
                .horizons_s
                .iter()
                .copied()
                .zip(mean.iter().copied())
                .collect();
            (label.clone(), points, false)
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
        title: title.to_owned(),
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

/// Writes `risk_maps.{png,svg}` into `dir`: one heat map of Risk(t) over (time, a_x) per
/// lateral behaviour of the assessment of the scene called `name`.
pub fn write_risk_maps(
    dir: &Path,
    name: &str,
    scene: &Scene,
    result: &Assessment,
    config: &RiskConfig,
) -> Result<()> {
    let n_times = result.time_s.len();
    let panels = result
        .maps
        .iter()
        .map(|m| HeatPanel {
            title: format!(
                "{} (target y = {} m)",
                lateral_title(m.lateral),
                m.target_y_m
            ),
            values: &m.risk,
            n_cols: n_times,
            n_rows: result.accel_mps2.len(),
            overlay: None,
        })
        .collect::<Vec<_>>();
    let panels = panels
        .into_iter()
        .enumerate()
        .map(|(m, p)| HeatPanel {
            overlay: Some(decision_overlay(result, m)),
            ..p
        })
        .collect();
    let value_range = risk_range(result.maps.iter().flat_map(|m| &m.risk));
    let first = |v: &[f64]| v.first().copied().unwrap_or(0.0);
    let last = |v: &[f64]| v.last().copied().unwrap_or(0.0);
    let figure = HeatFigure {
        title: format!(
            "Predictive collision risk, {name}: {} other vehicles ({} out of reach), horizon {} s",
            scene.others.len(),
            result.out_of_reach.len(),
            scene.horizon_s
        ),
        panels,
        x_centres: (first(&result.time_s), last(&result.time_s)),
        y_centres: (first(&result.accel_mps2), last(&result.accel_mps2)),
        x_label: "time since t0 (s)".into(),
        y_label: "longitudinal acceleration a_x (m/s²)".into(),
        value_label: "collision risk Risk(t) (-)".into(),
        value_range,
        panel_px: (480, 460),
        legend: Some(overlay_legend(config, 0)),
    };
    heat_maps_png(&dir.join("risk_maps.png"), &figure)?;
    heat_maps_svg(&dir.join("risk_maps.svg"), &figure)
}

fn lateral_title(lateral: Lateral) -> &'static str {
    match lateral {
        Lateral::Keep => "Lane keeping",
        Lateral::Left => "Left lane change",
        Lateral::Right => "Right lane change",
    }
}

/// Writes `reliability.{png,svg}` into `dir`: per bin of predicted P(contact), the fraction of
/// the candidates that touch the recorded futures, against the diagonal of a calibrated
/// probability.
pub fn write_reliability_diagram(
    dir: &Path,
    summary: &trajrisk::replay::ReplaySummary,
) -> Result<()> {
    let observed: Vec<(f64, f64)> = summary
        .reliability
        .iter()
        .filter_map(|b| b.observed.map(|o| (b.mean_predicted, o)))
        .collect();
    let diagonal = [(0.0, 0.0), (1.0, 1.0)];
    let figure = LineFigure {
        title: format!(
            "Reliability of P(contact) over {} replayed scenes",
            summary.scenes
        ),
        panels: vec![LinePanel {
            title: "observed against predicted probability of contact".to_owned(),
            x_label: "predicted P(contact), bin mean".to_owned(),
            y_label: "fraction touching the recorded futures".to_owned(),
            curves: vec![
                Curve {
                    label: "replayed candidates".to_owned(),
                    points: &observed,
                    reference: false,
                },
                Curve {
                    label: "calibrated".to_owned(),
                    points: &diagonal,
                    reference: true,
                },
            ],
        }],
        panel_px: (640, 560),
    };
    line_plots_png(&dir.join("reliability.png"), &figure)?;
    line_plots_svg(&dir.join("reliability.svg"), &figure)
}
