//! The scene figure of `assess`, in the layout of the paper's Figs. 8-11: (a) longitudinal
//! velocity over the history, (b) predicted trajectories with 1-sigma ellipses (for a Student t,
//! its highest-density ellipses of the same mass, 0.393) against the
//! ground truth, (c) the risk map under lane keeping, (d) under the lane change; and, beyond the
//! paper, (e)/(f) where the uncertainty-aware expected risk differs from the mean-prediction risk.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use trajrisk::pipeline::{PredictedScene, UncertainAssessment, ground_truth};
use trajrisk_core::{Gaussian2, Prediction};

use trajrisk_data::config::FrameProtocol;
use trajrisk_risk::{Assessment, Lateral};

use crate::figures::{decision_overlay, overlay_legend};
use crate::plot::{
    DecisionOverlay, FONT, LINE_COLOURS, colour, colour_bar, diverging, draw_overlay, edges,
    register_font, risk_range, symmetric_range,
};

/// One vehicle's series, positions relative to the ego's position at t0.
#[derive(Debug, Clone)]
pub struct VehicleSeries {
    pub label: String,
    /// Longitudinal velocity at each history point (t0 - 3 s .. t0), m/s.
    pub history_vx_mps: Vec<Option<f64>>,
    pub history_xy_m: Vec<Option<[f64; 2]>>,
    pub truth_xy_m: Vec<Option<[f64; 2]>>,
    pub prediction: Option<Prediction>,
    /// With a predictor of manoeuvre modes: every mode at least [`MIN_DRAWN_MODE`] probable,
    /// its probability and mean path (the most probable one is `prediction`, with ellipses).
    pub modes: Vec<(f64, Vec<[f64; 2]>)>,
}

/// Modes less probable than this are not drawn.
pub const MIN_DRAWN_MODE: f64 = 0.02;

/// A heat map of the figure.
#[derive(Debug, Clone)]
pub struct MapPanel {
    pub title: String,
    /// Row-major `[accel][time]`.
    pub values: Vec<f64>,
    /// The decision on this map (admissible intervals, contacts, the recommendation).
    pub overlay: DecisionOverlay,
}

/// Everything the figure shows.
#[derive(Debug, Clone)]
pub struct SceneFigure<'a> {
    pub title: String,
    /// The decision overlay's legend (which rule made the admissible set).
    pub legend: String,
    /// Times of the history points, s relative to t0.
    pub history_t_s: Vec<f64>,
    pub ego: VehicleSeries,
    pub others: Vec<VehicleSeries>,
    /// Lane markings (solid) or, without markings, lane centres (dashed), m.
    pub markings_y_m: Vec<f64>,
    pub lane_centres_y_m: Vec<f64>,
    pub time_s: &'a [f64],
    pub accel_mps2: &'a [f64],
    /// (c) and (d).
    pub risk: [MapPanel; 2],
    /// (e) and (f): expected minus mean risk, when the uncertainty-aware mode ran.
    pub difference: Option<[MapPanel; 2]>,
}

const ROW_PX: u32 = 440;
const BAR_PX: u32 = 130;
const PANEL_PX: u32 = 600;

fn size(fig: &SceneFigure) -> (u32, u32) {
    let rows = if fig.difference.is_some() { 3 } else { 2 };
    (2 * PANEL_PX + BAR_PX, rows * ROW_PX + 75)
}

/// Writes the figure as PNG and SVG (`<stem>.png`, `<stem>.svg`).
pub fn write_scene_figure(stem: &Path, fig: &SceneFigure) -> Result<()> {
    register_font()?;
    let png = stem.with_extension("png");
    {
        let root = BitMapBackend::new(&png, size(fig)).into_drawing_area();
        draw(&root, fig)?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    let svg = stem.with_extension("svg");
    {
        let root = SVGBackend::new(&svg, size(fig)).into_drawing_area();
        draw(&root, fig)?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    std::fs::metadata(&svg).with_context(|| format!("writing {}", svg.display()))?;
    Ok(())
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &SceneFigure) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    root.fill(&WHITE).map_err(err)?;
    let body = root
        .titled(&fig.title, (FONT, 22).into_font())
        .map_err(err)?
        .titled(&fig.legend, (FONT, 15).into_font())
        .map_err(err)?;
    let rows = body.split_evenly((if fig.difference.is_some() { 3 } else { 2 }, 1));
    let split = |row: &DrawingArea<DB, Shift>| {
        let (panels, bar) = row.split_horizontally(2 * PANEL_PX);
        let (left, right) = panels.split_horizontally(PANEL_PX);
        (left, right, bar)
    };
    let (a, b, _) = split(&rows[0]);
    velocity_panel(&a, fig).map_err(err)?;
    trajectory_panel(&b, fig).map_err(err)?;

    let (c, d, bar) = split(&rows[1]);
    // One range for both maps, from their values, so that the differences that decide show.
    let range = risk_range(fig.risk.iter().flat_map(|p| &p.values));
    for (area, panel) in [(&c, &fig.risk[0]), (&d, &fig.risk[1])] {
        heat_panel(area, fig, panel, range, colour).map_err(err)?;
    }
    colour_bar(&bar, range, "collision risk Risk(t) (-)", colour).map_err(err)?;
    if let (Some(diff), Some(row)) = (&fig.difference, rows.get(2)) {
        let (e, f, bar) = split(row);
        // The 99th percentile of |difference|: a thin band of large differences (where some
        // draws touch and the mean does not) must not wash out the rest.
        let mut abs: Vec<f64> = diff
            .iter()
            .flat_map(|p| &p.values)
            .map(|v| v.abs())
            .collect();
        abs.sort_by(f64::total_cmp);
        let q = abs.get(abs.len() * 99 / 100).copied().unwrap_or(0.0);
        let range = symmetric_range([q].iter());
        for (area, panel) in [(&e, &diff[0]), (&f, &diff[1])] {
            heat_panel(area, fig, panel, range, diverging).map_err(err)?;
        }
        colour_bar(&bar, range, "E[risk] − mean-prediction risk (-)", diverging).map_err(err)?;
    }
    Ok(())
}

/// A chart over plain f64 axes.
type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A captioned chart on `area` with labelled axes (`descs`: x, y), with or without grid lines.
fn panel_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    descs: (&str, &str),
    grid: bool,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 17).into_font())
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(55)
        .build_cartesian_2d(x, y)?;
    let mut mesh = chart.configure_mesh();
    if !grid {
        mesh.disable_mesh();
    }
    mesh.x_desc(descs.0)
        .y_desc(descs.1)
        .label_style((FONT, 13).into_font())
        .axis_desc_style((FONT, 15).into_font())
        .draw()?;
    Ok(chart)
}

fn series_style(k: usize) -> RGBColor {
    // The palette's last colour is black, the ego's: skip it for the others.
    LINE_COLOURS[k % (LINE_COLOURS.len() - 1)]
}

fn velocity_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &SceneFigure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let all = std::iter::once(&fig.ego).chain(&fig.others);
    let vs: Vec<f64> = all
        .clone()
        .flat_map(|s| s.history_vx_mps.iter().flatten().copied())
        .collect();
    let (lo, hi) = vs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo - 1.0, hi + 1.0)
    } else {
        (0.0, 1.0)
    };
    let t0 = fig.history_t_s.first().copied().unwrap_or(-3.0);
    let mut chart = panel_chart(
        area,
        "(a) longitudinal velocity over the history",
        t0..0.0,
        lo..hi,
        ("time relative to t0 (s)", "v_x (m/s)"),
        true,
    )?;
    for (k, s) in all.enumerate() {
        let colour = if k == 0 { BLACK } else { series_style(k - 1) };
        let points: Vec<(f64, f64)> = fig
            .history_t_s
            .iter()
            .zip(&s.history_vx_mps)
            .filter_map(|(&t, v)| v.map(|v| (t, v)))
            .collect();
        chart
            .draw_series(LineSeries::new(
                points,
                colour.stroke_width(if k == 0 { 3 } else { 2 }),
            ))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 12).into_font())
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}

/// The ellipse of `g` reaching `radius` of its sigmas (1: the 1-σ ellipse of a Gaussian) as a
/// closed polygon.
fn ellipse(g: &Gaussian2, radius: f64) -> Vec<(f64, f64)> {
    (0..=36)
        .map(|i| {
            let a = i as f64 / 36.0 * std::f64::consts::TAU;
            let [x, y] = g.at_whitened([radius * a.cos(), radius * a.sin()]);
            (x, y)
        })
        .collect()
}

fn trajectory_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &SceneFigure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let all: Vec<&VehicleSeries> = std::iter::once(&fig.ego).chain(&fig.others).collect();
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for s in &all {
        for p in s.history_xy_m.iter().chain(&s.truth_xy_m).flatten() {
            xs.push(p[0]);
            ys.push(p[1]);
        }
        if let Some(p) = &s.prediction {
            xs.extend(p.steps.iter().map(|g| g.mu_x_m));
        }
        for (_, path) in &s.modes {
            xs.extend(path.iter().map(|p| p[0]));
            ys.extend(path.iter().map(|p| p[1]));
        }
    }
    let bounds = |v: &[f64], pad: f64| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() {
            (lo - pad, hi + pad)
        } else {
            (-1.0, 1.0)
        }
    };
    let (x0, x1) = bounds(&xs, 5.0);
    // y: the lanes the vehicles are in, up to the next marking on each side.
    let (lo, hi) = bounds(&ys, 0.0);
    let below = fig
        .markings_y_m
        .iter()
        .copied()
        .filter(|&m| m <= lo)
        .fold(lo - 1.0, f64::max);
    let above = fig
        .markings_y_m
        .iter()
        .copied()
        .filter(|&m| m >= hi)
        .fold(hi + 1.0, f64::min);
    let (y0, y1) = (below - 0.3, above + 0.3);
    let mut chart = panel_chart(
        area,
        if fig.others.iter().any(|s| !s.modes.is_empty()) {
            "(b) most probable mode (solid; ellipses of 39 % mass at 1-5 s), other modes (thin, \
             width by probability) vs truth (dashed)"
        } else {
            "(b) predictions (solid; ellipses of 39 % mass, a Gaussian's 1σ, at 1-5 s) vs truth (dashed)"
        },
        x0..x1,
        y0..y1,
        (
            "x − (x_ego(t0) + v_ego(t0) t) (m): relative to the ego at its t0 speed",
            "y (m, left positive)",
        ),
        false,
    )?;
    for &y in &fig.markings_y_m {
        chart.draw_series(LineSeries::new(
            vec![(x0, y), (x1, y)],
            BLACK.mix(0.35).stroke_width(1),
        ))?;
    }
    if fig.markings_y_m.is_empty() {
        for &y in &fig.lane_centres_y_m {
            chart.draw_series(DashedLineSeries::new(
                vec![(x0, y), (x1, y)],
                6,
                6,
                BLACK.mix(0.25).stroke_width(1),
            ))?;
        }
    }
    for (k, s) in all.iter().enumerate() {
        let colour = if k == 0 { BLACK } else { series_style(k - 1) };
        let hist: Vec<(f64, f64)> = s
            .history_xy_m
            .iter()
            .flatten()
            .map(|p| (p[0], p[1]))
            .collect();
        chart.draw_series(LineSeries::new(hist, colour.mix(0.5).stroke_width(2)))?;
        let truth: Vec<(f64, f64)> = s
            .truth_xy_m
            .iter()
            .flatten()
            .map(|p| (p[0], p[1]))
            .collect();
        chart.draw_series(DashedLineSeries::new(truth, 5, 4, colour.stroke_width(2)))?;
        for (probability, path) in &s.modes {
            let width = (1.0 + 5.0 * probability).round() as u32;
            chart.draw_series(LineSeries::new(
                path.iter().map(|p| (p[0], p[1])),
                colour.mix(0.35 + 0.5 * probability).stroke_width(width),
            ))?;
        }
        if let Some(p) = &s.prediction {
            let mean: Vec<(f64, f64)> = p.steps.iter().map(|g| (g.mu_x_m, g.mu_y_m)).collect();
            chart.draw_series(LineSeries::new(mean.clone(), colour.stroke_width(2)))?;
            let per_s = (1.0 / p.step_s).round().max(1.0) as usize;
            for (k, g) in p.steps.iter().enumerate().skip(per_s - 1).step_by(per_s) {
                // The law's ellipse of the 1-σ ellipse's mass (0.393): the 1-σ ellipse of a
                // Gaussian, the wider highest-density ellipse of a Student t.
                let radius =
                    p.ellipse_radius(k, trajrisk_core::metrics::CALIBRATED_COVERAGE_1SIGMA);
                let outline = ellipse(g, radius);
                chart.draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    colour.mix(0.35),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    outline,
                    colour.stroke_width(2),
                )))?;
            }
        }
        if let Some(Some(p)) = s.history_xy_m.last() {
            chart.draw_series(std::iter::once(Text::new(
                s.label.clone(),
                (p[0], p[1]),
                (FONT, 12).into_font(),
            )))?;
        }
    }
    Ok(())
}

fn heat_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &SceneFigure,
    panel: &MapPanel,
    range: (f64, f64),
    scale: fn(f64, f64, f64) -> RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (nt, na) = (fig.time_s.len(), fig.accel_mps2.len());
    let first = |v: &[f64]| v.first().copied().unwrap_or(0.0);
    let last = |v: &[f64]| v.last().copied().unwrap_or(0.0);
    let (x0, x1, dx) = edges((first(fig.time_s), last(fig.time_s)), nt);
    let (y0, y1, dy) = edges((first(fig.accel_mps2), last(fig.accel_mps2)), na);
    let mut chart = panel_chart(
        area,
        &panel.title,
        x0..x1,
        y0..y1,
        ("time since t0 (s)", "a_x (m/s²)"),
        false,
    )?;
    chart.draw_series(
        (0..na)
            .flat_map(|a| (0..nt).map(move |t| (a, t)))
            .filter_map(|(a, t)| {
                let v = *panel.values.get(a * nt + t)?;
                let (cx, cy) = (fig.time_s[t], fig.accel_mps2[a]);
                Some(Rectangle::new(
                    [
                        (cx - dx / 2.0, cy - dy / 2.0),
                        (cx + dx / 2.0, cy + dy / 2.0),
                    ],
                    scale(v, range.0, range.1).filled(),
                ))
            }),
    )?;
    draw_overlay(&mut chart, &panel.overlay, fig.accel_mps2, (x0, x1), dy)?;
    Ok(())
}

/// The figure's data: positions relative to the ego at t0.
pub fn scene_figure<'a>(
    rec: &trajrisk_core::Recording,
    proto: &FrameProtocol,
    ps: &PredictedScene,
    mean: &'a Assessment,
    uncertain: Option<&'a UncertainAssessment>,
    model_label: &str,
    config: &trajrisk_risk::RiskConfig,
) -> SceneFigure<'a> {
    let ego_track = &rec.tracks[ps.ego];
    let x0 = ego_track.state_at(ps.frame).map_or(0.0, |s| s.x_m);
    // Panel (b) is drawn in a frame moving with the ego's speed at t0: x - (x_ego(t0) +
    // v_ego(t0) t). In road x a 5 s horizon spans some 250 m and the 1-sigma ellipses (a few
    // metres long) shrink to ticks; relative to the ego they stay legible, and the y axis is
    // stretched about 20:1 as in the paper's Fig. 8(b).
    let v0 = ego_track.state_at(ps.frame).map_or(0.0, |s| s.vx_mps);
    let hist_frames: Vec<i64> = (0..proto.history_len)
        .map(|h| proto.history_frame(ps.frame, h))
        .collect();
    let step_s = proto.step_frames as f64 / rec.frame_rate_hz;
    let shift = |t_s: f64| x0 + v0 * t_s;
    let series = |k: usize,
                  prediction: Option<&trajrisk_core::Prediction>,
                  modes: Option<&trajrisk::pipeline::ModePrediction>,
                  label: String| {
        let t = &rec.tracks[k];
        // A prediction in the panel's frame, moving with the ego's speed at t0.
        let relative = |p: &trajrisk_core::Prediction| Prediction {
            step_s: p.step_s,
            dof: p.dof.clone(),
            steps: p
                .steps
                .iter()
                .enumerate()
                .map(|(j, g)| Gaussian2 {
                    mu_x_m: g.mu_x_m - shift((j + 1) as f64 * p.step_s),
                    ..*g
                })
                .collect(),
        };
        let modes = modes
            .filter(|m| m.modes.len() > 1)
            .map(|m| {
                let best = m.most_probable();
                (0..m.modes.len())
                    .filter(|&i| i != best && m.probability[i] >= MIN_DRAWN_MODE)
                    .map(|i| (m.probability[i], relative(&m.modes[i]).means_m()))
                    .collect()
            })
            .unwrap_or_default();
        VehicleSeries {
            modes,
            label,
            history_vx_mps: hist_frames
                .iter()
                .map(|&f| t.state_at(f).map(|s| s.vx_mps))
                .collect(),
            history_xy_m: hist_frames
                .iter()
                .map(|&f| {
                    let t_s = (f - ps.frame) as f64 / rec.frame_rate_hz;
                    t.state_at(f).map(|s| [s.x_m - shift(t_s), s.y_m])
                })
                .collect(),
            truth_xy_m: ground_truth(rec, proto, k, ps.frame)
                .into_iter()
                .enumerate()
                .map(|(j, p)| p.map(|p| [p[0] - shift((j + 1) as f64 * step_s), p[1]]))
                .collect(),
            prediction: prediction.map(relative),
        }
    };
    let ego = series(ps.ego, None, None, format!("ego {}", ego_track.track_id));
    let others = ps
        .others
        .iter()
        .zip(&ps.predictions)
        .enumerate()
        .filter(|(_, (k, _))| {
            // Keep the trajectory panel readable: vehicles within 120 m of the ego.
            rec.tracks[**k]
                .state_at(ps.frame)
                .is_some_and(|s| (s.x_m - x0).abs() <= 120.0)
        })
        .map(|(i, (&k, p))| {
            let tag = if p.is_some() { "" } else { " (CV)" };
            let modes = ps.modes.get(i).and_then(Option::as_ref);
            series(
                k,
                p.as_ref(),
                modes,
                format!("{}{tag}", rec.tracks[k].track_id),
            )
        })
        .collect();
    // (c) lane keeping; (d) the lane change whose best candidate is safest.
    let keep = mean
        .maps
        .iter()
        .position(|m| m.lateral == Lateral::Keep)
        .unwrap_or(0);
    let best_of = |m: usize| {
        mean.candidates
            .iter()
            .filter(|c| c.lateral == mean.maps[m].lateral)
            .map(|c| c.max_risk)
            .fold(f64::INFINITY, f64::min)
    };
    let change = (0..mean.maps.len())
        .filter(|&m| m != keep)
        .min_by(|&a, &b| best_of(a).total_cmp(&best_of(b)))
        .unwrap_or(keep);
    let title = |m: usize, what: &str| {
        let map = &mean.maps[m];
        let name = match map.lateral {
            Lateral::Keep => "lane keeping",
            Lateral::Left => "left lane change",
            Lateral::Right => "right lane change",
        };
        format!("{what} under {name} (y → {:.1} m)", map.target_y_m)
    };
    let difference = uncertain.map(|u| {
        [keep, change].map(|m| {
            let values: Vec<f64> = u.expected_maps[m]
                .iter()
                .zip(&mean.maps[m].risk)
                .map(|(e, r)| e - r)
                .collect();
            let largest = values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let what = if m == keep { "(e)" } else { "(f)" };
            MapPanel {
                title: format!(
                    "{}, max |Δ| {largest:.3}",
                    title(m, &format!("{what} E[risk] − mean risk"))
                ),
                values,
                overlay: decision_overlay(mean, m),
            }
        })
    });
    let carriageway = rec.carriageways.get(ego_track.carriageway);
    SceneFigure {
        legend: overlay_legend(config, uncertain.map_or(0, |u| u.samples)),
        title: format!(
            "Recording {}, ego {}, t0 = frame {} ({} s step; model: {}); recommended: {} at {:+.1} m/s²{}",
            rec.recording_id,
            ego_track.track_id,
            ps.frame,
            step_s,
            model_label,
            mean.recommended().lateral.as_str(),
            mean.recommended().accel_mps2,
            if mean.recommendation.admissible {
                ""
            } else {
                " (not admissible)"
            }
        ),
        history_t_s: (0..proto.history_len)
            .map(|h| -((proto.history_len - 1 - h) as f64) * step_s)
            .collect(),
        ego,
        others,
        markings_y_m: carriageway
            .map(|c| c.markings_y_m.clone())
            .unwrap_or_default(),
        lane_centres_y_m: carriageway
            .map(|c| c.lane_centres_y_m.clone())
            .unwrap_or_default(),
        time_s: &mean.time_s,
        accel_mps2: &mean.accel_mps2,
        risk: [
            MapPanel {
                title: title(keep, "(c) risk"),
                values: mean.maps[keep].risk.clone(),
                overlay: decision_overlay(mean, keep),
            },
            MapPanel {
                title: title(change, "(d) risk"),
                values: mean.maps[change].risk.clone(),
                overlay: decision_overlay(mean, change),
            },
        ],
        difference,
    }
}
