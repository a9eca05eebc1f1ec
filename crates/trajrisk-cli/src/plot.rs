//! Figures: heat maps with a shared colour bar, as PNG (embedded font, no system fonts needed)
//! and SVG.

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// DejaVu Sans (see `assets/README.md`), registered as plotters' "sans-serif".
const FONT_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
pub(crate) const FONT: &str = "sans-serif";

/// One panel: a value per cell of a regular grid, `values[row * n_cols + col]`, row 0 at the
/// bottom (smallest y).
#[derive(Debug, Clone)]
pub struct HeatPanel<'a> {
    /// Panel title.
    pub title: String,
    /// Cell values, row-major.
    pub values: &'a [f64],
    /// Number of columns (x cells).
    pub n_cols: usize,
    /// Number of rows (y cells).
    pub n_rows: usize,
    /// What to draw over the cells (the decision), if anything.
    pub overlay: Option<DecisionOverlay>,
}

/// The decision drawn over a risk map whose rows are a_x values: the admissible a_x
/// intervals outlined, the first contact of each row marked, the recommended row pointed at.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DecisionOverlay {
    /// Admissible a_x intervals `(lowest, highest)` (row centres), m/s².
    pub admissible_mps2: Vec<(f64, f64)>,
    /// Per row (a_x ascending): the first contact time, s, if the row touches a vehicle.
    pub first_contact_s: Vec<Option<f64>>,
    /// The recommended a_x, when it is on this map, m/s².
    pub recommended_mps2: Option<f64>,
}

/// A colour range that shows the differences in `values`: their span rounded out to 0.05,
/// at least 0.1 wide, within [0, 1].
pub fn risk_range<'a>(values: impl IntoIterator<Item = &'a f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let mut lo = ((lo / 0.05).floor() * 0.05).clamp(0.0, 1.0);
    let mut hi = ((hi / 0.05).ceil() * 0.05).clamp(0.0, 1.0);
    if hi - lo < 0.1 {
        hi = (lo + 0.1).min(1.0);
        lo = hi - 0.1;
    }
    (lo, hi)
}

/// A symmetric range `(-m, m)` for signed differences: the largest |value| rounded up to
/// 1-2-5 steps, at least 0.01.
pub fn symmetric_range<'a>(values: impl IntoIterator<Item = &'a f64>) -> (f64, f64) {
    let m = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, &v| a.max(v.abs()));
    let steps = [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0];
    let m = steps.iter().copied().find(|&s| m <= s).unwrap_or(1.0);
    (-m, m)
}

/// Draws `overlay` on a chart whose x is time (s) and y a_x (m/s²) with rows `dy` apart.
pub(crate) fn draw_overlay<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    overlay: &DecisionOverlay,
    accel_mps2: &[f64],
    (x0, x1): (f64, f64),
    dy: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    // Rows outside every admissible interval are hatched, so that what is not acceptable
    // reads as such whatever its colour (a risk map's colour alone hardly separates a 0.45
    // that touches nobody from a 0.5 that does); the cells keep their colour under the hatch.
    let (lo_edge, hi_edge) = match (accel_mps2.first(), accel_mps2.last()) {
        (Some(&a), Some(&b)) => (a - dy / 2.0, b + dy / 2.0),
        _ => return Ok(()),
    };
    let mut blocked = Vec::new();
    let mut start = lo_edge;
    let mut intervals = overlay.admissible_mps2.clone();
    intervals.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(lo, hi) in &intervals {
        if lo - dy / 2.0 > start {
            blocked.push((start, lo - dy / 2.0));
        }
        start = start.max(hi + dy / 2.0);
    }
    if hi_edge > start {
        blocked.push((start, hi_edge));
    }
    let hatch = BLACK.mix(0.35).stroke_width(1);
    for (lo, hi) in blocked {
        chart.draw_series(
            hatch_lines(
                (x0, x1),
                (lo, hi),
                (x1 - x0) / 25.0,
                (hi_edge - lo_edge) / (x1 - x0),
            )
            .map(|seg| PathElement::new(seg, hatch)),
        )?;
    }
    // Contacts: a small black cross at the first contact time of each row.
    let crosses = overlay
        .first_contact_s
        .iter()
        .zip(accel_mps2)
        .filter_map(|(t, &a)| t.map(|t| (t, a)));
    chart
        .draw_series(crosses.map(|(t, a)| Cross::new((t, a), 2, BLACK.mix(0.8).stroke_width(1))))?;
    // The admissible intervals: a white band edge with a black line inside, visible on any
    // colour of the scale.
    for &(lo, hi) in &overlay.admissible_mps2 {
        let rect = [(x0, lo - dy / 2.0), (x1, hi + dy / 2.0)];
        chart.draw_series(std::iter::once(Rectangle::new(rect, WHITE.stroke_width(4))))?;
        chart.draw_series(std::iter::once(Rectangle::new(rect, BLACK.stroke_width(1))))?;
    }
    if let Some(a) = overlay.recommended_mps2 {
        let w = (x1 - x0) * 0.04;
        let tri = vec![(x1 - w, a), (x1, a + 3.0 * dy), (x1, a - 3.0 * dy)];
        chart.draw_series(std::iter::once(Polygon::new(tri.clone(), WHITE.filled())))?;
        chart.draw_series(std::iter::once(PathElement::new(
            [tri.clone(), vec![tri[0]]].concat(),
            BLACK.stroke_width(1),
        )))?;
    }
    Ok(())
}

/// Diagonal hatch lines `spacing` apart (in x) filling the band `lo..hi` of a chart spanning
/// `x0..x1`, rising `slope` units of y per unit of x, each clipped to the band's rectangle.
fn hatch_lines(
    (x0, x1): (f64, f64),
    (lo, hi): (f64, f64),
    spacing: f64,
    slope: f64,
) -> impl Iterator<Item = Vec<(f64, f64)>> {
    let run = (hi - lo) / slope;
    let n = if spacing > 0.0 && run.is_finite() {
        ((x1 - x0 + run) / spacing).ceil() as usize
    } else {
        0
    };
    (0..n).filter_map(move |i| {
        // The line through (xs, lo) and (xs + run, hi), cut to x0..x1.
        let xs = x0 - run + i as f64 * spacing;
        let (a, b) = (xs.max(x0), (xs + run).min(x1));
        (b > a).then(|| vec![(a, lo + (a - xs) * slope), (b, lo + (b - xs) * slope)])
    })
}

/// Several heat maps side by side on the same axes, sharing one colour scale.
#[derive(Debug, Clone)]
pub struct HeatFigure<'a> {
    /// Figure title.
    pub title: String,
    /// The panels, left to right.
    pub panels: Vec<HeatPanel<'a>>,
    /// x of the first and last column centres.
    pub x_centres: (f64, f64),
    /// y of the first and last row centres.
    pub y_centres: (f64, f64),
    /// x axis label, with unit.
    pub x_label: String,
    /// y axis label, with unit.
    pub y_label: String,
    /// Colour bar label, with unit.
    pub value_label: String,
    /// Values mapped to the ends of the colour scale (clamped outside).
    pub value_range: (f64, f64),
    /// Size of one panel in pixels (width, height).
    pub panel_px: (u32, u32),
    /// A second title line (e.g. what the overlay marks mean).
    pub legend: Option<String>,
}

impl HeatFigure<'_> {
    fn size_px(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as u32;
        let legend = if self.legend.is_some() { 25 } else { 0 };
        (
            self.panel_px.0 * n + COLOUR_BAR_PX,
            self.panel_px.1 + TITLE_PX + legend,
        )
    }
}

const COLOUR_BAR_PX: u32 = 130;
const TITLE_PX: u32 = 40;

pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_TTF).is_ok());
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the embedded font is not a valid TrueType font"))
    }
}

/// Writes `figure` as a PNG file.
pub fn heat_maps_png(path: &Path, figure: &HeatFigure) -> Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, figure.size_px()).into_drawing_area();
    draw(&root, figure).with_context(|| format!("drawing {}", path.display()))?;
    root.present()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes `figure` as an SVG file.
pub fn heat_maps_svg(path: &Path, figure: &HeatFigure) -> Result<()> {
    register_font()?;
    let root = SVGBackend::new(path, figure.size_px()).into_drawing_area();
    draw(&root, figure).with_context(|| format!("drawing {}", path.display()))?;
    root.present()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("writing {}", path.display()))
}

/// Cell edges around evenly spaced centres: `(lo, hi, step)` for `n` centres.
pub(crate) fn edges(centres: (f64, f64), n: usize) -> (f64, f64, f64) {
    let step = if n > 1 {
        (centres.1 - centres.0) / (n - 1) as f64
    } else {
        1.0
    };
    (centres.0 - step / 2.0, centres.1 + step / 2.0, step)
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &HeatFigure) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    root.fill(&WHITE).map_err(err)?;
    let mut body = root
        .titled(&fig.title, (FONT, 22).into_font())
        .map_err(err)?;
    if let Some(legend) = &fig.legend {
        body = body.titled(legend, (FONT, 15).into_font()).map_err(err)?;
    }
    let (panels_area, bar_area) = body.split_horizontally(body.dim_in_pixel().0 - COLOUR_BAR_PX);
    let areas = panels_area.split_evenly((1, fig.panels.len().max(1)));
    let (vmin, vmax) = fig.value_range;
    for (area, panel) in areas.iter().zip(&fig.panels) {
        let (x0, x1, dx) = edges(fig.x_centres, panel.n_cols);
        let (y0, y1, dy) = edges(fig.y_centres, panel.n_rows);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, 18).into_font())
            .margin(8)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(fig.x_label.as_str())
            .y_desc(fig.y_label.as_str())
            .label_style((FONT, 13).into_font())
            .axis_desc_style((FONT, 15).into_font())
            .draw()
            .map_err(err)?;
        let cells = (0..panel.n_rows).flat_map(|r| (0..panel.n_cols).map(move |c| (r, c)));
        chart
            .draw_series(cells.map(|(r, c)| {
                let v = panel.values[r * panel.n_cols + c];
                let (cx, cy) = (
                    fig.x_centres.0 + c as f64 * dx,
                    fig.y_centres.0 + r as f64 * dy,
                );
                Rectangle::new(
                    [
                        (cx - dx / 2.0, cy - dy / 2.0),
                        (cx + dx / 2.0, cy + dy / 2.0),
                    ],
                    colour(v, vmin, vmax).filled(),
                )
            }))
            .map_err(err)?;
        if let Some(overlay) = &panel.overlay {
            let rows: Vec<f64> = (0..panel.n_rows)
                .map(|r| fig.y_centres.0 + r as f64 * dy)
                .collect();
            draw_overlay(&mut chart, overlay, &rows, (x0, x1), dy).map_err(err)?;
        }
    }
    colour_bar(&bar_area, fig.value_range, &fig.value_label, colour).map_err(err)?;
    Ok(())
}

pub(crate) fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (vmin, vmax): (f64, f64),
    label: &str,
    scale: fn(f64, f64, f64) -> RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let span: Range<f64> = vmin..vmax;
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(53)
        .margin_left(10)
        .margin_right(65)
        .y_label_area_size(0)
        .right_y_label_area_size(45)
        .build_cartesian_2d(0.0..1.0, span.clone())?
        .set_secondary_coord(0.0..1.0, span);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .disable_y_axis()
        .draw()?;
    chart
        .configure_secondary_axes()
        .y_desc(label)
        .label_style((FONT, 13).into_font())
        .axis_desc_style((FONT, 15).into_font())
        .draw()?;
    const STEPS: usize = 100;
    let h = (vmax - vmin) / STEPS as f64;
    chart.draw_series((0..STEPS).map(|k| {
        let lo = vmin + k as f64 * h;
        Rectangle::new(
            [(0.0, lo), (1.0, lo + h)],
            scale(lo + h / 2.0, vmin, vmax).filled(),
        )
    }))?;
    Ok(())
}

/// Viridis, by linear interpolation between nine of its colours.
pub fn colour(value: f64, vmin: f64, vmax: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let u = if vmax > vmin {
        ((value - vmin) / (vmax - vmin)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let u = if u.is_nan() { 0.0 } else { u };
    let pos = u * (STOPS.len() - 1) as f64;
    let k = (pos as usize).min(STOPS.len() - 2);
    let f = pos - k as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Blue - white - red, for signed differences centred on the middle of the range.
pub fn diverging(value: f64, vmin: f64, vmax: f64) -> RGBColor {
    let u = if vmax > vmin {
        ((value - vmin) / (vmax - vmin)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let u = if u.is_nan() { 0.5 } else { u };
    let mix = |a: f64, b: f64, f: f64| (a + f * (b - a)).round() as u8;
    if u < 0.5 {
        let f = u / 0.5;
        RGBColor(
            mix(33.0, 255.0, f),
            mix(102.0, 255.0, f),
            mix(172.0, 255.0, f),
        )
    } else {
        let f = (u - 0.5) / 0.5;
        RGBColor(
            mix(255.0, 178.0, f),
            mix(255.0, 24.0, f),
            mix(255.0, 43.0, f),
        )
    }
}

/// One curve of a line panel: points in data coordinates, drawn as a polyline with markers.
#[derive(Debug, Clone)]
pub struct Curve<'a> {
    /// Legend entry.
    pub label: String,
    /// The points, in the order they are joined.
    pub points: &'a [(f64, f64)],
    /// Drawn as a thin grey line without markers (for reference curves such as baselines;
    /// successive ones in lighter greys).
    pub reference: bool,
}

/// One panel of a [`LineFigure`]: curves on shared axes with a legend.
#[derive(Debug, Clone)]
pub struct LinePanel<'a> {
    /// Panel title.
    pub title: String,
    /// x axis label, with unit.
    pub x_label: String,
    /// y axis label, with unit.
    pub y_label: String,
    /// The curves; the axes span all their finite points.
    pub curves: Vec<Curve<'a>>,
}

/// Line plots side by side (learning curves, RMSE over the horizon).
#[derive(Debug, Clone)]
pub struct LineFigure<'a> {
    /// Figure title.
    pub title: String,
    /// The panels, left to right.
    pub panels: Vec<LinePanel<'a>>,
    /// Size of one panel in pixels (width, height).
    pub panel_px: (u32, u32),
}

impl LineFigure<'_> {
    fn size_px(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as u32;
        (self.panel_px.0 * n, self.panel_px.1 + TITLE_PX)
    }
}

/// Writes `figure` as a PNG file.
pub fn line_plots_png(path: &Path, figure: &LineFigure) -> Result<()> {
    register_font()?;
    let root = BitMapBackend::new(path, figure.size_px()).into_drawing_area();
    draw_lines(&root, figure).with_context(|| format!("drawing {}", path.display()))?;
    root.present()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes `figure` as an SVG file.
pub fn line_plots_svg(path: &Path, figure: &LineFigure) -> Result<()> {
    register_font()?;
    let root = SVGBackend::new(path, figure.size_px()).into_drawing_area();
    draw_lines(&root, figure).with_context(|| format!("drawing {}", path.display()))?;
    root.present()
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| format!("writing {}", path.display()))
}

/// Distinct colours for the curves (Okabe-Ito, colour-blind safe), cycled.
pub(crate) const LINE_COLOURS: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// Grey levels of reference curves, cycled.
const REFERENCE_GREYS: [u8; 3] = [40, 130, 190];

/// The range of `values` padded by 5 % (a unit span around a single value; 0..1 when empty).
fn padded_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
    (lo - pad)..(hi + pad)
}

fn draw_lines<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &LineFigure) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    root.fill(&WHITE).map_err(err)?;
    let body = root
        .titled(&fig.title, (FONT, 22).into_font())
        .map_err(err)?;
    let areas = body.split_evenly((1, fig.panels.len().max(1)));
    for (area, panel) in areas.iter().zip(&fig.panels) {
        let all = || panel.curves.iter().flat_map(|c| c.points.iter());
        let xs = padded_range(all().map(|p| p.0));
        let ys = padded_range(all().map(|p| p.1));
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, 18).into_font())
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(xs, ys)
            .map_err(err)?;
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style((FONT, 13).into_font())
            .axis_desc_style((FONT, 15).into_font())
            .draw()
            .map_err(err)?;
        let (mut coloured, mut greys) = (0, 0);
        for curve in &panel.curves {
            let points: Vec<(f64, f64)> = curve
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let style = if curve.reference {
                let level = REFERENCE_GREYS[greys % REFERENCE_GREYS.len()];
                greys += 1;
                RGBColor(level, level, level).stroke_width(1)
            } else {
                let c = LINE_COLOURS[coloured % LINE_COLOURS.len()];
                coloured += 1;
                c.stroke_width(2)
            };
            let marker_style = style.filled();
            chart
                .draw_series(std::iter::once(PathElement::new(points.clone(), style)))
                .map_err(err)?
                .label(curve.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            if !curve.reference {
                chart
                    .draw_series(points.iter().map(|&p| Circle::new(p, 3, marker_style)))
                    .map_err(err)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13).into_font())
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_scale_ends_and_clamps() {
        assert_eq!(colour(0.0, 0.0, 1.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0, 0.0, 1.0), RGBColor(253, 231, 37));
        assert_eq!(colour(7.0, 0.0, 1.0), RGBColor(253, 231, 37));
        assert_eq!(colour(f64::NAN, 0.0, 1.0), RGBColor(68, 1, 84));
    }

    #[test]
    fn hatch_lines_stay_in_their_band_and_cover_it() {
        let (x0, x1, lo, hi) = (0.0, 5.0, -1.2, 0.7);
        let lines: Vec<_> = hatch_lines((x0, x1), (lo, hi), 0.2, 2.0).collect();
        assert!(!lines.is_empty());
        for seg in &lines {
            for &(x, y) in seg {
                assert!((x0..=x1).contains(&x) && (lo - 1e-12..=hi + 1e-12).contains(&y));
            }
            // Slope 2 in data units.
            let ((ax, ay), (bx, by)) = (seg[0], seg[1]);
            assert!(((by - ay) / (bx - ax) - 2.0).abs() < 1e-9);
        }
        // Every point of the band's bottom edge is within one spacing of a line start.
        let mut starts: Vec<f64> = lines
            .iter()
            .filter(|s| (s[0].1 - lo).abs() < 1e-12)
            .map(|s| s[0].0)
            .collect();
        starts.sort_by(f64::total_cmp);
        assert!(starts[0] <= x0 + 0.2 && *starts.last().unwrap() >= x1 - 0.2);
        assert!(starts.windows(2).all(|w| w[1] - w[0] <= 0.2 + 1e-9));
    }

    #[test]
    fn edges_surround_the_centres() {
        let (lo, hi, step) = edges((0.0, 5.0), 51);
        assert!((step - 0.1).abs() < 1e-12);
        assert!((lo + 0.05).abs() < 1e-12 && (hi - 5.05).abs() < 1e-12);
    }

    #[test]
    fn padded_range_spans_finite_values() {
        let r = padded_range([1.0, f64::NAN, 3.0].into_iter());
        assert!((r.start - 0.9).abs() < 1e-12 && (r.end - 3.1).abs() < 1e-12);
        assert_eq!(padded_range(std::iter::empty()), 0.0..1.0);
        let one = padded_range(std::iter::once(2.0));
        assert!((one.start - 1.5).abs() < 1e-12 && (one.end - 2.5).abs() < 1e-12);
    }
}
