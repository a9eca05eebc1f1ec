//! The critical instants of a screening: how many rows cross each threshold, and the worst
//! vehicles (each at its worst instant) with what `trajrisk assess` needs to look at them.

use std::path::PathBuf;

use serde::Serialize;
use trajrisk_data::read::Format;

use super::{Screen, ScreenRow, ScreenSummary};

/// What counts as critical.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Thresholds {
    /// `ttc_s` and `ttc_1d_s` below this, s.
    pub ttc_s: f64,
    /// `thw_s` below this, s.
    pub thw_s: f64,
    /// `p_contact` above this.
    pub p_contact: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            ttc_s: 1.5,
            thw_s: 0.5,
            p_contact: 0.1,
        }
    }
}

/// Rows crossing each threshold.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CriticalCounts {
    /// `ttc_s < thresholds.ttc_s` (boxes at constant velocity).
    pub ttc_s: usize,
    /// `ttc_1d_s < thresholds.ttc_s` (the same-lane leader; negative values, an overlapping
    /// leader, included).
    pub ttc_1d_s: usize,
    /// `thw_s < thresholds.thw_s`.
    pub thw_s: usize,
    /// `p_contact > thresholds.p_contact`.
    pub p_contact: usize,
    /// Rows crossing at least one threshold.
    pub any: usize,
    /// Vehicles with at least one such row.
    pub vehicles: usize,
}

/// How to assess one instant with `trajrisk assess`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AssessTarget {
    /// `--format`.
    pub format: &'static str,
    /// `--input`: the recording's files.
    pub input: Vec<PathBuf>,
    /// `--recording`.
    pub recording: i64,
    /// `--ego`.
    pub ego: i64,
    /// `--frame`.
    pub frame: i64,
    /// The whole command line.
    pub command: String,
}

/// One vehicle at its worst instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalInstant {
    /// The thresholds it crosses: `ttc_s`, `ttc_1d_s`, `thw_s`, `p_contact`.
    pub criteria: Vec<&'static str>,
    /// The row.
    #[serde(flatten)]
    pub row: ScreenRow,
    /// How to assess it.
    pub assess: AssessTarget,
}

/// The summary `trajrisk screen --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalJson {
    /// The Parquet file written.
    pub out: PathBuf,
    /// Totals of the screening.
    pub summary: ScreenSummary,
    /// The thresholds.
    pub thresholds: Thresholds,
    /// Rows crossing them.
    pub counts: CriticalCounts,
    /// The worst vehicles, worst first: most thresholds crossed, then the smallest TTC
    /// (`ttc_s` or `ttc_1d_s`, negative read as 0), the smallest `thw_s`, the largest
    /// `p_contact`.
    pub worst: Vec<CriticalInstant>,
}

fn criteria(r: &ScreenRow, t: &Thresholds) -> Vec<&'static str> {
    let below = |v: Option<f64>, limit: f64| v.is_some_and(|v| v < limit);
    let mut out = Vec::new();
    if below(r.ttc_s, t.ttc_s) {
        out.push("ttc_s");
    }
    if below(r.ttc_1d_s, t.ttc_s) {
        out.push("ttc_1d_s");
    }
    if below(r.thw_s, t.thw_s) {
        out.push("thw_s");
    }
    if r.p_contact.is_some_and(|p| p > t.p_contact) {
        out.push("p_contact");
    }
    out
}

/// Thresholds crossed, minus the smallest TTC, minus thw, p_contact: larger is worse.
type Severity = (usize, f64, f64, f64);

/// Severity order: larger is worse.
fn severity(r: &ScreenRow, n_criteria: usize) -> Severity {
    let ttc = [r.ttc_s, r.ttc_1d_s.map(|t| t.max(0.0))]
        .into_iter()
        .flatten()
        .fold(f64::INFINITY, f64::min);
    (
        n_criteria,
        -ttc,
        -r.thw_s.unwrap_or(f64::INFINITY),
        r.p_contact.unwrap_or(0.0),
    )
}

fn shell_word(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:+,".contains(c))
    {
        s.to_owned()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// Counts the critical rows of `screen` and lists the `n` worst vehicles; `inputs` are the
/// paths the screening read (an `assess` of an NGSIM or CommonRoad recording needs them all,
/// its recordings being numbered in input order).
pub fn critical(
    screen: &Screen,
    format: Format,
    inputs: &[PathBuf],
    thresholds: &Thresholds,
    n: usize,
    out: PathBuf,
) -> CriticalJson {
    let mut counts = CriticalCounts::default();
    // Per vehicle its worst critical row: (severity, row index).
    let mut worst: std::collections::BTreeMap<(i64, i64), (Severity, usize)> =
        std::collections::BTreeMap::new();
    for (i, r) in screen.rows.iter().enumerate() {
        let c = criteria(r, thresholds);
        if c.is_empty() {
            continue;
        }
        counts.any += 1;
        for name in &c {
            match *name {
                "ttc_s" => counts.ttc_s += 1,
                "ttc_1d_s" => counts.ttc_1d_s += 1,
                "thw_s" => counts.thw_s += 1,
                _ => counts.p_contact += 1,
            }
        }
        let s = severity(r, c.len());
        let e = worst.entry((r.recording, r.vehicle_id)).or_insert((s, i));
        if s.partial_cmp(&e.0) == Some(std::cmp::Ordering::Greater) {
            *e = (s, i);
        }
    }
    counts.vehicles = worst.len();
    let mut ranked: Vec<(Severity, usize)> = worst.into_values().collect();
    ranked.sort_by(|a, b| {
        b.0.partial_cmp(&a.0)
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.1.cmp(&b.1))
    });
    let worst = ranked
        .into_iter()
        .take(n)
        .map(|(_, i)| {
            let row = screen.rows[i].clone();
            let input = match format {
                Format::Highd => screen
                    .recordings
                    .iter()
                    .find(|s| s.recording == row.recording)
                    .map(|s| s.files.clone())
                    .unwrap_or_default(),
                Format::Ngsim | Format::Commonroad => inputs.to_vec(),
            };
            let mut command = format!("trajrisk assess --format {} --input", format.name());
            for f in &input {
                command.push(' ');
                command.push_str(&shell_word(&f.to_string_lossy()));
            }
            command.push_str(&format!(
                " --recording {} --ego {} --frame {}",
                row.recording, row.vehicle_id, row.frame
            ));
            CriticalInstant {
                criteria: criteria(&row, thresholds),
                assess: AssessTarget {
                    format: format.name(),
                    input,
                    recording: row.recording,
                    ego: row.vehicle_id,
                    frame: row.frame,
                    command,
                },
                row,
            }
        })
        .collect();
    CriticalJson {
        out,
        summary: screen.summary.clone(),
        thresholds: *thresholds,
        counts,
        worst,
    }
}
