//! Every table and report the commands print or write: plain-text tables (prepare summary,
//! metrics, scenes, risk summary), Markdown tables (the demo's metrics, the experiments') and
//! the Markdown-to-HTML page of the demo report.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use base64::Engine as _;
use trajrisk_core::HorizonMetrics;
use trajrisk_core::scene::Scene;
use trajrisk_data::events::Event;
use trajrisk_data::prepare::{SkippedTracks, SplitCounts, Summary};
use trajrisk_data::samples::DropCounts;
use trajrisk_risk::{Assessment, CandidateRisk};

/// The summary of `prepare` as a plain-text table: one row per recording and a total.
pub fn prepare_table(s: &Summary) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>9} {:>9} {:>8} {:>7} {:>6} {:>6} | dropped: {:>8} {:>8} {:>6} | skipped tracks: {:>5} {:>4}",
        "recording",
        "rows",
        "vehicles",
        "train",
        "val",
        "test",
        "history",
        "future",
        "block",
        "short",
        "gaps"
    );
    let mut line = |name: String,
                    rows,
                    vehicles,
                    w: &SplitCounts,
                    d: &DropCounts,
                    k: &SkippedTracks| {
        let _ = writeln!(
            out,
            "{name:>9} {rows:>9} {vehicles:>8} {:>7} {:>6} {:>6} |          {:>8} {:>8} {:>6} |                 {:>5} {:>4}",
            w.train,
            w.val,
            w.test,
            d.incomplete_history,
            d.incomplete_future,
            d.crosses_split_block,
            k.too_short,
            k.with_gaps
        );
    };
    for r in &s.recordings {
        line(
            r.recording_id.to_string(),
            r.rows,
            r.vehicles,
            &r.windows,
            &r.dropped,
            &r.skipped_tracks,
        );
    }
    line(
        "total".to_owned(),
        s.rows,
        s.vehicles,
        &s.windows,
        &s.dropped,
        &s.skipped_tracks,
    );
    out
}

/// A one-model plain-text metrics table (RMSE per horizon, ADE, FDE).
pub fn metrics_table(name: &str, m: &HorizonMetrics) -> String {
    let mut out = String::new();
    let heads: Vec<String> = m.horizons_s.iter().map(|h| format!("{h} s")).collect();
    let _ = writeln!(
        out,
        "{:<16} {:>8} {} {:>7} {:>7}",
        "model",
        "samples",
        heads.iter().map(|h| format!("{h:>7}")).collect::<String>(),
        "ADE",
        "FDE"
    );
    let _ = writeln!(
        out,
        "{:<16} {:>8} {} {:>7.3} {:>7.3}",
        name,
        m.samples,
        m.rmse_m
            .iter()
            .map(|r| format!("{r:>7.3}"))
            .collect::<String>(),
        m.ade_m,
        m.fde_m
    );
    out
}

/// The NLL and 1-σ / 2-σ coverage rows under [`metrics_table`] (empty when the metrics have
/// no Gaussians).
pub fn nll_line(m: &HorizonMetrics) -> String {
    let mut out = String::new();
    for (name, values) in [
        ("NLL", &m.nll),
        ("coverage 1σ", &m.coverage_1sigma),
        ("coverage 2σ", &m.coverage_2sigma),
        ("|e_x| <= σ_x", &m.coverage_1sigma_x),
        ("|e_y| <= σ_y", &m.coverage_1sigma_y),
    ] {
        if let Some(values) = values {
            let cells: Vec<String> = values.iter().map(|v| format!("{v:>7.3}")).collect();
            out.push_str(&format!("{name:<16} {:>8} {}\n", "", cells.join("")));
        }
    }
    out
}

/// The figures of a prediction of several modes, on one line.
pub fn modes_line(m: &trajrisk_core::mixture::ModeMetrics) -> String {
    let opt = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.3}"));
    format!(
        "{} modes: min ADE {:.3} m, min FDE {:.3} m, miss rate (min FDE > 2 m) {:.3}, \
         manoeuvre accuracy {}, lateral Brier score {}",
        m.modes,
        m.min_ade_m,
        m.min_fde_m,
        m.miss_rate_2m,
        opt(m.manoeuvre_accuracy),
        opt(m.brier_lateral)
    )
}

/// One named row of a Markdown metrics table.
#[derive(Debug, Clone)]
pub struct MetricsRow {
    /// The model's name.
    pub name: String,
    /// Its scores.
    pub metrics: HorizonMetrics,
}

/// A Markdown metrics table: one row per model, RMSE per horizon (of the first row), ADE, FDE.
pub fn metrics_markdown(rows: &[MetricsRow]) -> String {
    let mut out = String::new();
    let heads: Vec<String> = rows
        .first()
        .map(|r| {
            r.metrics
                .horizons_s
                .iter()
                .map(|h| format!("{h} s"))
                .collect()
        })
        .unwrap_or_default();
    let _ = writeln!(
        out,
        "| model | samples | {} | ADE | FDE |",
        heads.join(" | ")
    );
    let _ = writeln!(out, "|---|---|{}---|---|", "---|".repeat(heads.len()));
    for r in rows {
        let cells: Vec<String> = r.metrics.rmse_m.iter().map(|v| format!("{v:.3}")).collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.3} | {:.3} |",
            r.name,
            r.metrics.samples,
            cells.join(" | "),
            r.metrics.ade_m,
            r.metrics.fde_m
        );
    }
    out
}

/// `values` with `digits` decimals.
pub fn cells(values: &[f64], digits: usize) -> Vec<String> {
    values.iter().map(|v| format!("{v:.digits$}")).collect()
}

/// Mean and sample standard deviation of the RMSE per horizon over runs (standard deviation 0
/// for one run).
pub fn mean_sd(runs: &[&HorizonMetrics]) -> (Vec<f64>, Vec<f64>) {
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

/// One variant's row of an experiment table.
#[derive(Debug, Clone)]
pub struct ExperimentRow<'a> {
    /// Row label.
    pub label: String,
    /// The OV and SV feature columns (the feature study's extra columns), if shown.
    pub features: Option<(String, String)>,
    /// The variant's runs, one per seed (a variant without runs has no row).
    pub runs: Vec<&'a HorizonMetrics>,
}

/// The Markdown table of an experiment: one row per variant, then CV and CA; RMSE per horizon
/// (mean ± sample standard deviation with several seeds) and the last horizon's ratio to CV.
/// `features` adds the OV and SV feature columns (Table III).
pub fn experiment_table(
    features: bool,
    rows: &[ExperimentRow<'_>],
    cv: &HorizonMetrics,
    ca: &HorizonMetrics,
) -> String {
    let mut out = String::new();
    let heads: Vec<String> = cv.horizons_s.iter().map(|h| format!("{h} s")).collect();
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
    for row in rows {
        if row.runs.is_empty() {
            continue;
        }
        let (mean, sd) = mean_sd(&row.runs);
        let values: Vec<String> = if row.runs.len() > 1 {
            mean.iter()
                .zip(&sd)
                .map(|(m, s)| format!("{m:.3} ± {s:.3}"))
                .collect()
        } else {
            cells(&mean, 3)
        };
        let lead = match (&row.features, features) {
            (Some((ov, sv)), true) => format!("| {} | {ov} | {sv} |", row.label),
            (None, true) => format!("| {} | | |", row.label),
            (_, false) => format!("| {} |", row.label),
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

/// The plain-text table of `scenes`.
pub fn scenes_table(scenes: &[Event]) -> Result<String> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>9} {:>7} {:>8} {:<14} {:>8} {:>7} {:>8}",
        "recording", "ego_id", "frame", "kind", "other_id", "gap_m", "dv_mps"
    );
    for s in scenes {
        let kind = serde_json::to_value(s.kind)?;
        let _ = writeln!(
            out,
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
        let _ = writeln!(out, "no scene of this kind found");
    }
    Ok(out)
}

/// The plain-text summary of `risk`: per lateral behaviour the safest candidate and how many
/// collide, then the recommendation.
pub fn risk_summary(path: &Path, scene: &Scene, result: &Assessment) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "scene {}: {} other vehicles, horizon {} s, {} candidates ({} lateral x {} a_x)",
        path.display(),
        scene.others.len(),
        scene.horizon_s,
        result.candidates.len(),
        result.maps.len(),
        result.accel_mps2.len()
    );
    let _ = writeln!(
        out,
        "lateral  target_y_m  lowest_max_risk  at_a_x_mps2  colliding_candidates"
    );
    for map in &result.maps {
        let of_map: Vec<&CandidateRisk> = result
            .candidates
            .iter()
            .filter(|c| c.lateral == map.lateral)
            .collect();
        let best = of_map
            .iter()
            .min_by(|a, b| a.max_risk.total_cmp(&b.max_risk));
        let colliding = of_map
            .iter()
            .filter(|c| c.vehicles.iter().any(|v| v.collides))
            .count();
        if let Some(best) = best {
            let _ = writeln!(
                out,
                "{:<8} {:>10.2} {:>16.4} {:>12.1} {:>21}",
                map.lateral.as_str(),
                map.target_y_m,
                best.max_risk,
                best.accel_mps2,
                format!("{colliding} of {}", of_map.len())
            );
        }
    }
    for o in &result.optional {
        let _ = writeln!(
            out,
            "admissible: {} at a_x {:+.1} .. {:+.1} m/s²",
            o.lateral.as_str(),
            o.accel_min_mps2,
            o.accel_max_mps2
        );
    }
    let r = result.recommended();
    let _ = writeln!(
        out,
        "recommended: {} (target y = {} m), a_x = {:.1} m/s² ({}), max risk {:.4}; {}",
        r.lateral.as_str(),
        r.target_y_m,
        r.accel_mps2,
        r.longitudinal.as_str(),
        r.max_risk,
        result.recommendation.reason
    );
    if !result.out_of_reach.is_empty() {
        let _ = writeln!(
            out,
            "out of reach (left out of the union): {} vehicle(s), ids {:?}",
            result.out_of_reach.len(),
            result.out_of_reach
        );
    }
    out
}

/// Markdown to a minimal self-contained HTML page: headings, paragraphs, tables, code blocks
/// and `![alt](file.png)` images (relative to `dir`) inlined as data URIs.
pub fn html(markdown: &str, dir: &Path) -> String {
    let mut out = String::from(
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>trajrisk demo</title><style>\
         body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}\
         table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}\
         th{background:#eee}pre{background:#f6f6f6;padding:1em;overflow:auto}img{max-width:100%}</style></head><body>\n",
    );
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut in_code = false;
    let mut in_table = false;
    for line in markdown.lines() {
        if line.starts_with("```") {
            out.push_str(if in_code { "</pre>\n" } else { "<pre>" });
            in_code = !in_code;
            continue;
        }
        if in_code {
            out.push_str(&esc(line));
            out.push('\n');
            continue;
        }
        if line.starts_with('|') {
            if line.starts_with("|---") {
                continue;
            }
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                out.push_str("<table>");
                in_table = true;
            }
            out.push_str("<tr>");
            for c in cells {
                let _ = write!(out, "<{tag}>{}</{tag}>", esc(c));
            }
            out.push_str("</tr>\n");
            continue;
        } else if in_table {
            out.push_str("</table>\n");
            in_table = false;
        }
        if let Some(h) = line.strip_prefix("### ") {
            let _ = writeln!(out, "<h3>{}</h3>", esc(h));
        } else if let Some(h) = line.strip_prefix("## ") {
            let _ = writeln!(out, "<h2>{}</h2>", esc(h));
        } else if let Some(h) = line.strip_prefix("# ") {
            let _ = writeln!(out, "<h1>{}</h1>", esc(h));
        } else if let Some(img) = line.strip_prefix("![") {
            let (alt, rest) = img.split_once("](").unwrap_or(("", ""));
            let file = rest.trim_end_matches(')');
            match std::fs::read(dir.join(file)) {
                Ok(bytes) => {
                    let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
                    let _ = writeln!(
                        out,
                        "<p><img alt=\"{}\" src=\"data:image/png;base64,{b64}\"></p>",
                        esc(alt)
                    );
                }
                Err(_) => {
                    let _ = writeln!(out, "<p>(figure {} missing)</p>", esc(file));
                }
            }
        } else if !line.trim().is_empty() {
            let _ = writeln!(out, "<p>{}</p>", esc(line));
        }
    }
    if in_table {
        out.push_str("</table>\n");
    }
    out.push_str("</body></html>\n");
    out
}

/// The Markdown report of a replay: the outcome rows (with the predictions, with constant
/// velocity) and the reliability table of P(contact).
pub fn replay_report(s: &trajrisk::replay::ReplaySummary, model: &str) -> String {
    let mut out = String::new();
    let skipped: usize = s.skipped.values().sum();
    let _ = writeln!(
        out,
        "{} scenes replayed with {model} ({skipped} instants not assessed{}; {} futures extended at constant velocity after their recording ends; a contact-free candidate existed in {} scenes)\n",
        s.scenes,
        if s.skipped.is_empty() {
            String::new()
        } else {
            format!(
                ": {}",
                s.skipped
                    .iter()
                    .map(|(k, n)| format!("{k} {n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
        s.truncated_futures,
        s.contact_free_exists
    );
    let _ = writeln!(
        out,
        "| engine fed | touches a vehicle ahead | touches one behind | nothing admissible | median abs(a_x - current a_x) |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for (name, r) in [
        ("the predictions", &s.predicted),
        ("constant velocity", &s.constant_velocity),
    ] {
        let _ = writeln!(
            out,
            "| {name} | {} ({:.1} %) | {} ({:.1} %) | {} | {:.2} m/s² |",
            r.touches_ahead,
            100.0 * r.ahead_fraction,
            r.touches_behind,
            100.0 * r.behind_fraction,
            r.not_admissible,
            r.median_accel_change_mps2
        );
    }
    let _ = writeln!(
        out,
        "\nReliability of P(contact): every candidate's predicted probability against contact with the recorded futures\n"
    );
    let _ = writeln!(
        out,
        "| predicted P | candidates | touching | mean predicted | observed |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for b in &s.reliability {
        let _ = writeln!(
            out,
            "| {} {:.3} - {:.3} | {} | {} | {:.3} | {} |",
            if b.p_min == 0.0 { "[" } else { "(" },
            b.p_min,
            b.p_max,
            b.candidates,
            b.touching,
            b.mean_predicted,
            b.observed.map_or("-".to_owned(), |o| format!("{o:.3}"))
        );
    }
    if let Some(f) = s.low_p_touching_fraction {
        let _ = writeln!(
            out,
            "\nCandidates with P <= 0.01: {}, of which {:.2} % touch the recorded futures.",
            s.low_p_candidates,
            100.0 * f
        );
    }
    out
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
            coverage_1sigma: None,
            coverage_2sigma: None,
            coverage_1sigma_x: None,
            coverage_1sigma_y: None,
            ade_m: 0.0,
            fde_m: 0.0,
            modes: None,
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
        let run = metrics(&[0.5, 1.0]);
        let rows = [
            ExperimentRow {
                label: "Channel 1".to_owned(),
                features: None,
                runs: Vec::new(),
            },
            ExperimentRow {
                label: "Channel 1 + Channel 2 + Channel 3".to_owned(),
                features: None,
                runs: vec![&run],
            },
        ];
        let t = experiment_table(false, &rows, &metrics(&[1.0, 2.0]), &metrics(&[1.5, 4.0]));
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
}
