//! The CommonRoad scenario reader (XML, plain or `.gz`): one file is one recording.
//!
//! Layouts: 2017a/2018a/2018b (`<obstacle>` with `<role>dynamic</role>`, the trajectory's states
//! hold `time/exact` in **seconds**) and 2020a and later (`<dynamicObstacle>` with an
//! `<initialState>` and a `<trajectory>`, `time/exact` an **integer step** of `timeStepSize`).
//!
//! Quirks converted here, once:
//! - positions are box centres in a local world frame; they become the road frame of
//!   [`crate::roadframe`]: `x` is the arc length along the centre line of the longest lane (its
//!   lanelets chained through unique successor links), `y` the signed offset, left positive, so
//!   curved roads keep parallel lanes at a constant `y`;
//! - `velocity` and `acceleration` are along the vehicle's `orientation`; they are projected
//!   on the road's axes at the vehicle's position (a missing acceleration is derived from the
//!   velocities); with smoothing on (the default, as for NGSIM: real tracking noise) positions
//!   are smoothed and velocities and accelerations derived from them instead;
//! - lanes come from the lanelets: a lane is a chain of lanelets, lanes are ordered from left
//!   to right by their `adjacentRight`/`adjacentLeft` links (ties by lateral offset), lane 0 is
//!   the leftmost; a state's lane is the lanelet that holds its centre (the nearest lane centre
//!   when none does); a lane's centre `y` is the median offset of its centre line;
//! - states are resampled to the protocol's step when the file's `timeStepSize` does not
//!   divide it (linear interpolation);
//! - set-based obstacles (occupancy sets) are skipped and counted, as are static obstacles,
//!   shapes other than a rectangle, non-vehicle types and vehicles driving against the road.

mod lanes;
mod tracks;
mod xml;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};
use trajrisk_core::{Carriageway, Recording, VehicleSize};

use crate::error::{DataError, Result};
use crate::filter::Butterworth1;
use crate::highd::ReadStats;
use crate::io::read_maybe_gz;
use lanes::{build_lanes, read_lanelet};
use tracks::build_tracks;
use xml::{Ctx, Obstacle, RawState, child, children, classify, read_state};

/// Versions with `<obstacle><role>` and times in seconds.
pub const OLD_VERSIONS: [&str; 3] = ["2017a", "2018a", "2018b"];
/// Versions with `<dynamicObstacle>` and times in integer steps.
pub const NEW_VERSIONS: [&str; 11] = [
    "2020a", "2020b", "2021a", "2021b", "2022a", "2022b", "2023a", "2023b", "2024a", "2024b",
    "2025a",
];
/// The largest time step accepted (10^7 steps: 11.6 days at 0.1 s), so a corrupt time cannot
/// make the frame index of a recording explode.
pub const MAX_TIME_STEP: f64 = 1e7;
/// Obstacle types read as vehicles; other dynamic types are skipped.
pub const VEHICLE_TYPES: [&str; 8] = [
    "car",
    "truck",
    "bus",
    "motorcycle",
    "taxi",
    "priorityVehicle",
    "parkedVehicle",
    "unknown",
];

/// Finds the scenario files under `path`: a directory (every `*.xml` and `*.xml.gz` in it,
/// sorted) or one file.
pub fn discover(path: &Path) -> Result<Vec<PathBuf>> {
    crate::io::discover_files(
        path,
        &[".xml"],
        "CommonRoad scenario (*.xml, optionally .gz)",
    )
}

/// The scenario's name for split groups: the file name without `.gz` and `.xml`.
pub fn scenario_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = crate::io::strip_gz(&name);
    stem.strip_suffix(".xml").unwrap_or(stem).to_owned()
}

/// Reads one CommonRoad scenario as recording `recording_id`. `step_s` is the protocol's
/// sampling interval: a file whose `timeStepSize` does not divide it is resampled to it. A
/// file of more than `max_input_bytes` (decompressed) is refused.
pub fn read_file(
    path: &Path,
    recording_id: i64,
    smoothing_cutoff_hz: Option<f64>,
    step_s: f64,
    max_input_bytes: u64,
) -> Result<(Recording, ReadStats)> {
    let bytes = read_maybe_gz(path, max_input_bytes)?;
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(DataError::Empty {
            path: path.to_owned(),
        });
    }
    let text = std::str::from_utf8(&bytes).map_err(|e| DataError::Malformed {
        path: path.to_owned(),
        line: 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64,
        message: format!("invalid UTF-8: {e}"),
    })?;
    let doc = Document::parse(text).map_err(|e| {
        let pos = e.pos();
        DataError::Xml {
            path: path.to_owned(),
            line: u64::from(pos.row),
            column: u64::from(pos.col),
            element: "?".to_owned(),
            message: format!("malformed XML: {e}"),
        }
    })?;
    let ctx = Ctx { path, doc: &doc };
    let root = doc.root_element();
    if root.tag_name().name() != "commonRoad" {
        return Err(ctx.err(root, "the root element must be `<commonRoad>`"));
    }
    let version = root.attribute("commonRoadVersion").unwrap_or("").trim();
    let old_layout = if OLD_VERSIONS.contains(&version) {
        true
    } else if NEW_VERSIONS.contains(&version) {
        false
    } else {
        return Err(ctx.err(
            root,
            format!(
                "unknown commonRoadVersion `{version}` (known: {} with times in seconds; {} with integer time steps)",
                OLD_VERSIONS.join(", "),
                NEW_VERSIONS.join(", ")
            ),
        ));
    };
    let dt_text = root
        .attribute("timeStepSize")
        .ok_or_else(|| ctx.err(root, "missing attribute `timeStepSize`"))?;
    let frame_s: f64 = dt_text
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| (0.001..=10.0).contains(v))
        .ok_or_else(|| {
            ctx.err(
                root,
                format!("attribute `timeStepSize`: `{dt_text}` is not a number of seconds in [0.001, 10]"),
            )
        })?;

    let lanelets = children(root, "lanelet")
        .map(|n| read_lanelet(&ctx, n))
        .collect::<Result<Vec<_>>>()?;
    let lanes = build_lanes(&ctx, root, lanelets)?;

    // Native rate, or the protocol's step when the file's step does not divide it.
    let ratio = step_s / frame_s;
    let resample_to =
        ((ratio - ratio.round()).abs() > 1e-6 || ratio.round() < 1.0).then_some(step_s);
    let out_frame_s = resample_to.unwrap_or(frame_s);
    let filter = smoothing_cutoff_hz
        .filter(|&fc| fc < 0.5 / out_frame_s)
        .map(|fc| Butterworth1::new(fc, 1.0 / out_frame_s));

    let mut stats = ReadStats::default();
    let mut tracks = Vec::new();
    let mut seen_ids = HashMap::new();
    for node in root.children().filter(Node::is_element) {
        let (node, state_nodes) = match classify(&ctx, node, old_layout)? {
            Obstacle::Trajectory { node, states } => (node, states),
            Obstacle::SetBased => {
                stats.set_based_skipped += 1;
                continue;
            }
            Obstacle::Other => {
                if matches!(
                    node.tag_name().name(),
                    "obstacle" | "staticObstacle" | "environmentObstacle" | "phantomObstacle"
                ) {
                    stats.other_skipped += 1;
                }
                continue;
            }
        };
        let id = ctx.id(node)?;
        if seen_ids.insert(id, ()).is_some() {
            return Err(ctx.err(node, format!("obstacle id {id} appears twice")));
        }
        let kind = ctx.child(node, "type")?;
        let kind = kind.text().unwrap_or("").trim();
        let shape = ctx.child(node, "shape")?;
        let Some(rect) = child(shape, "rectangle") else {
            stats.other_skipped += 1;
            continue;
        };
        if !VEHICLE_TYPES.contains(&kind) {
            stats.other_skipped += 1;
            continue;
        }
        let dim = |name: &str| -> Result<f64> {
            let n = ctx.child(rect, name)?;
            let v = ctx.number(n)?;
            if v <= 0.0 {
                return Err(ctx.err(n, format!("must be positive, got {v}")));
            }
            Ok(v)
        };
        let size = VehicleSize {
            length_m: dim("length")?,
            width_m: dim("width")?,
        };
        let mut raw: Vec<RawState> = Vec::with_capacity(state_nodes.len());
        for s in &state_nodes {
            let st = read_state(&ctx, *s, old_layout, frame_s)?;
            if let Some(prev) = raw.last()
                && st.step <= prev.step
            {
                return Err(ctx.err(
                    *s,
                    format!(
                        "time step {} of obstacle {id} goes backwards or repeats (previous state had step {})",
                        st.step, prev.step
                    ),
                ));
            }
            raw.push(st);
        }
        stats.rows += raw.len() as u64;
        if raw.is_empty() {
            continue;
        }
        let built = build_tracks(
            id,
            size,
            &raw,
            &lanes,
            frame_s,
            resample_to,
            filter.as_ref(),
        );
        let mean_vx = {
            let (sum, n) = built
                .iter()
                .flat_map(|t| &t.states)
                .fold((0.0, 0usize), |(s, n), st| (s + st.vx_mps, n + 1));
            sum / n.max(1) as f64
        };
        if mean_vx < 0.0 {
            // Against the road's direction: another carriageway this frame does not describe.
            stats.other_skipped += 1;
            continue;
        }
        stats.vehicles += 1;
        if built.len() > 1 {
            stats.vehicles_with_gaps += 1;
        }
        tracks.extend(built);
    }
    if stats.vehicles == 0 && stats.set_based_skipped == 0 && stats.other_skipped == 0 {
        return Err(DataError::Empty {
            path: path.to_owned(),
        });
    }
    let recording = Recording {
        recording_id,
        frame_rate_hz: 1.0 / out_frame_s,
        carriageways: vec![Carriageway {
            direction: 0,
            lane_centres_y_m: lanes.centres_y_m.clone(),
            markings_y_m: lanes.markings_y_m.clone(),
        }],
        tracks,
    };
    Ok((recording, stats))
}
