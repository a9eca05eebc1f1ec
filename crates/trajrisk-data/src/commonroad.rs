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

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};
use trajrisk_core::{Carriageway, RecordedTrack, Recording, VehicleSize};

use crate::assemble::states_from_positions;
use crate::error::{DataError, Result};
use crate::filter::Butterworth1;
use crate::highd::ReadStats;
use crate::io::read_maybe_gz;
use crate::roadframe::RoadLine;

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

/// Error context: the file and the parsed document, for positions.
struct Ctx<'a, 'input> {
    path: &'a Path,
    doc: &'a Document<'input>,
}

impl Ctx<'_, '_> {
    fn err(&self, node: Node, message: impl Into<String>) -> DataError {
        let pos = self.doc.text_pos_at(node.range().start);
        DataError::Xml {
            path: self.path.to_owned(),
            line: u64::from(pos.row),
            column: u64::from(pos.col),
            element: node.tag_name().name().to_owned(),
            message: message.into(),
        }
    }

    fn child<'a, 'i>(&self, node: Node<'a, 'i>, name: &str) -> Result<Node<'a, 'i>> {
        child(node, name).ok_or_else(|| self.err(node, format!("missing `<{name}>`")))
    }

    /// The number in an element's text.
    fn number(&self, node: Node) -> Result<f64> {
        let text = node.text().unwrap_or("").trim();
        let v: f64 = text
            .parse()
            .map_err(|_| self.err(node, format!("`{text}` is not a number")))?;
        if !v.is_finite() {
            return Err(self.err(node, format!("`{text}` is not finite")));
        }
        Ok(v)
    }

    /// The `<exact>` value of child `name` of `node`; `None` when the child is absent. Interval
    /// values are refused.
    fn exact(&self, node: Node, name: &str) -> Result<Option<f64>> {
        let Some(c) = child(node, name) else {
            return Ok(None);
        };
        if let Some(e) = child(c, "exact") {
            return self.number(e).map(Some);
        }
        if child(c, "intervalStart").is_some() || child(c, "intervalEnd").is_some() {
            return Err(self.err(
                c,
                "interval values are not supported (only `<exact>` values)",
            ));
        }
        Err(self.err(c, "missing `<exact>`"))
    }

    fn required_exact(&self, node: Node, name: &str) -> Result<f64> {
        self.exact(node, name)?
            .ok_or_else(|| self.err(node, format!("missing `<{name}>`")))
    }

    fn point(&self, node: Node) -> Result<[f64; 2]> {
        Ok([
            self.number(self.child(node, "x")?)?,
            self.number(self.child(node, "y")?)?,
        ])
    }

    fn id(&self, node: Node) -> Result<i64> {
        let text = node
            .attribute("id")
            .ok_or_else(|| self.err(node, "missing attribute `id`"))?;
        text.trim()
            .parse()
            .map_err(|_| self.err(node, format!("attribute `id`: `{text}` is not an integer")))
    }
}

fn child<'a, 'i>(node: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == name)
}

fn children<'a, 'i: 'a>(node: Node<'a, 'i>, name: &'a str) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == name)
}

/// One lanelet as read.
#[derive(Debug)]
struct Lanelet {
    id: i64,
    left: Vec<[f64; 2]>,
    right: Vec<[f64; 2]>,
    successors: Vec<i64>,
    predecessors: Vec<i64>,
    /// Same-direction neighbours.
    adjacent_right: Option<i64>,
    adjacent_left: Option<i64>,
    /// Axis-aligned bounding box `[min_x, min_y, max_x, max_y]` of the polygon.
    bbox: [f64; 4],
}

impl Lanelet {
    fn centre(&self) -> Vec<[f64; 2]> {
        let n = self.left.len().max(self.right.len());
        let (l, r) = (resample(&self.left, n), resample(&self.right, n));
        l.iter()
            .zip(&r)
            .map(|(a, b)| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])
            .collect()
    }

    /// Point in the polygon of the left bound and the reversed right bound (even-odd rule).
    fn contains(&self, q: [f64; 2]) -> bool {
        if q[0] < self.bbox[0] || q[0] > self.bbox[2] || q[1] < self.bbox[1] || q[1] > self.bbox[3]
        {
            return false;
        }
        let poly: Vec<[f64; 2]> = self
            .left
            .iter()
            .chain(self.right.iter().rev())
            .copied()
            .collect();
        let mut inside = false;
        let mut j = poly.len() - 1;
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[j]);
            if (a[1] > q[1]) != (b[1] > q[1]) {
                let x = a[0] + (q[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                if q[0] < x {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }
}

/// `n` points at equal arc-length fractions of a polyline (its own points when it has `n`).
fn resample(line: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    if line.len() == n || line.len() < 2 || n < 2 {
        return line.to_vec();
    }
    let mut cum = vec![0.0];
    for w in line.windows(2) {
        let last = cum.last().copied().unwrap_or(0.0);
        cum.push(last + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
    }
    let total = cum.last().copied().unwrap_or(0.0).max(1e-12);
    (0..n)
        .map(|k| {
            let s = total * k as f64 / (n - 1) as f64;
            let i = cum.partition_point(|&c| c <= s).clamp(1, line.len() - 1);
            let seg = (cum[i] - cum[i - 1]).max(1e-12);
            let t = ((s - cum[i - 1]) / seg).clamp(0.0, 1.0);
            let (a, b) = (line[i - 1], line[i]);
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        })
        .collect()
}

fn read_bound(ctx: &Ctx, lanelet: Node, name: &str) -> Result<Vec<[f64; 2]>> {
    let b = ctx.child(lanelet, name)?;
    let pts = children(b, "point")
        .map(|p| ctx.point(p))
        .collect::<Result<Vec<_>>>()?;
    if pts.len() < 2 {
        return Err(ctx.err(b, format!("needs at least 2 points, got {}", pts.len())));
    }
    Ok(pts)
}

fn read_lanelet(ctx: &Ctx, node: Node) -> Result<Lanelet> {
    let left = read_bound(ctx, node, "leftBound")?;
    let right = read_bound(ctx, node, "rightBound")?;
    let refs = |name: &str| -> Result<Vec<i64>> {
        children(node, name)
            .map(|c| {
                let r = c
                    .attribute("ref")
                    .ok_or_else(|| ctx.err(c, "missing attribute `ref`"))?;
                r.trim()
                    .parse()
                    .map_err(|_| ctx.err(c, format!("attribute `ref`: `{r}` is not an integer")))
            })
            .collect()
    };
    let same_dir = |name: &str| -> Result<Option<i64>> {
        match child(node, name) {
            Some(c) if c.attribute("drivingDir") != Some("opposite") => {
                Ok(refs(name)?.first().copied())
            }
            _ => Ok(None),
        }
    };
    let mut bbox = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in left.iter().chain(&right) {
        bbox = [
            bbox[0].min(p[0]),
            bbox[1].min(p[1]),
            bbox[2].max(p[0]),
            bbox[3].max(p[1]),
        ];
    }
    Ok(Lanelet {
        id: ctx.id(node)?,
        left,
        right,
        successors: refs("successor")?,
        predecessors: refs("predecessor")?,
        adjacent_right: same_dir("adjacentRight")?,
        adjacent_left: same_dir("adjacentLeft")?,
        bbox,
    })
}

/// The lanes of a scenario in the road frame.
#[derive(Debug)]
struct Lanes {
    reference: RoadLine,
    lanelets: Vec<Lanelet>,
    /// Ordered lane index per lanelet (`None`: a lanelet against the road's direction).
    lane_of: Vec<Option<i16>>,
    /// Lane centres' offsets, index 0 = leftmost, m.
    centres_y_m: Vec<f64>,
    /// Marking offsets from left to right, m.
    markings_y_m: Vec<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Chains lanelets into lanes (through unique successor links), picks the longest lane's
/// centre line as the reference, and orders the lanes from left to right.
fn build_lanes(ctx: &Ctx, root: Node, lanelets: Vec<Lanelet>) -> Result<Lanes> {
    if lanelets.is_empty() {
        return Err(ctx.err(
            root,
            "no `<lanelet>`: the road frame needs at least one lane",
        ));
    }
    let index: HashMap<i64, usize> = lanelets
        .iter()
        .enumerate()
        .map(|(i, l)| (l.id, i))
        .collect();
    // next[i]: the unique successor j of i whose unique predecessor is i.
    let next: Vec<Option<usize>> = lanelets
        .iter()
        .map(|l| match l.successors.as_slice() {
            [s] => index.get(s).copied().filter(|&j| {
                let preds: Vec<usize> = lanelets[j]
                    .predecessors
                    .iter()
                    .filter_map(|p| index.get(p).copied())
                    .collect();
                preds.is_empty() || preds == [index[&l.id]]
            }),
            _ => None,
        })
        .collect();
    let mut has_prev = vec![false; lanelets.len()];
    for j in next.iter().flatten() {
        has_prev[*j] = true;
    }
    let mut chain_of = vec![usize::MAX; lanelets.len()];
    let mut chains: Vec<Vec<usize>> = Vec::new();
    let starts = (0..lanelets.len())
        .filter(|&i| !has_prev[i])
        .chain(0..lanelets.len());
    for start in starts {
        if chain_of[start] != usize::MAX {
            continue;
        }
        let mut chain = Vec::new();
        let mut cur = Some(start);
        while let Some(i) = cur {
            if chain_of[i] != usize::MAX {
                break;
            }
            chain_of[i] = chains.len();
            chain.push(i);
            cur = next[i];
        }
        chains.push(chain);
    }
    let centre_lines: Vec<Option<RoadLine>> = chains
        .iter()
        .map(|c| {
            let pts: Vec<[f64; 2]> = c.iter().flat_map(|&i| lanelets[i].centre()).collect();
            RoadLine::new(&pts)
        })
        .collect();
    // The longest lane; lanes within 0.5 m of it count as equally long and the first in file
    // order wins, so the choice does not hang on rounding.
    let longest = centre_lines
        .iter()
        .flatten()
        .map(RoadLine::length_m)
        .fold(f64::NEG_INFINITY, f64::max);
    let Some(reference) = centre_lines
        .iter()
        .flatten()
        .find(|l| l.length_m() >= longest - 0.5)
        .cloned()
    else {
        return Err(ctx.err(root, "no lanelet has a usable centre line"));
    };
    // Median offset of each chain, sampled every metre; chains running against the reference
    // are left out of the carriageway.
    let mut offset: Vec<Option<f64>> = Vec::with_capacity(chains.len());
    for line in &centre_lines {
        let Some(line) = line else {
            offset.push(None);
            continue;
        };
        // Every metre, but at most MAX_OFFSET_SAMPLES points: a corrupt coordinate (found by the
        // fuzzer: a lanelet 10^12 m long) made this loop run for hours.
        let n = line.length_m().ceil().clamp(1.0, MAX_OFFSET_SAMPLES as f64) as usize;
        let samples: Vec<_> = (0..=n)
            .map(|k| reference.project(line.to_world(line.length_m() * k as f64 / n as f64, 0.0)))
            .collect();
        let forward = samples.last().map_or(0.0, |p| p.s_m) >= samples[0].s_m;
        offset.push(forward.then(|| median(samples.iter().map(|p| p.d_m).collect())));
    }
    // Lane-level "right of" edges from the adjacency links.
    let mut right_of: Vec<Vec<usize>> = vec![Vec::new(); chains.len()];
    for (i, l) in lanelets.iter().enumerate() {
        if let Some(j) = l.adjacent_right.and_then(|r| index.get(&r).copied()) {
            right_of[chain_of[i]].push(chain_of[j]);
        }
        if let Some(j) = l.adjacent_left.and_then(|r| index.get(&r).copied()) {
            right_of[chain_of[j]].push(chain_of[i]);
        }
    }
    let lanes: Vec<usize> = (0..chains.len()).filter(|&c| offset[c].is_some()).collect();
    let mut indegree: HashMap<usize, usize> = lanes.iter().map(|&c| (c, 0)).collect();
    for &c in &lanes {
        right_of[c].sort_unstable();
        right_of[c].dedup();
        right_of[c].retain(|&r| r != c && indegree.contains_key(&r));
        for &r in &right_of[c] {
            *indegree.entry(r).or_default() += 1;
        }
    }
    // Kahn's order; among lanes free to come next, the leftmost (largest offset) first.
    let mut order: Vec<usize> = Vec::with_capacity(lanes.len());
    let mut free: Vec<usize> = lanes.iter().copied().filter(|c| indegree[c] == 0).collect();
    while !free.is_empty() {
        free.sort_by(|a, b| {
            offset[*a]
                .unwrap_or(0.0)
                .total_cmp(&offset[*b].unwrap_or(0.0))
        });
        let Some(c) = free.pop() else { break };
        order.push(c);
        for &r in &right_of[c] {
            if let Some(d) = indegree.get_mut(&r) {
                *d -= 1;
                if *d == 0 {
                    free.push(r);
                }
            }
        }
    }
    if order.len() != lanes.len() {
        // Contradictory adjacency (a cycle): order by offset alone.
        order = lanes.clone();
        order.sort_by(|a, b| {
            offset[*b]
                .unwrap_or(0.0)
                .total_cmp(&offset[*a].unwrap_or(0.0))
        });
    }
    let mut lane_of_chain = vec![None; chains.len()];
    for (k, &c) in order.iter().enumerate() {
        lane_of_chain[c] = Some(k as i16);
    }
    let lane_of = chain_of.iter().map(|&c| lane_of_chain[c]).collect();
    let centres_y_m: Vec<f64> = order.iter().map(|&c| offset[c].unwrap_or(0.0)).collect();
    let bound_offset = |c: usize, left: bool| {
        median(
            chains[c]
                .iter()
                .flat_map(|&i| {
                    if left {
                        &lanelets[i].left
                    } else {
                        &lanelets[i].right
                    }
                })
                .map(|p| reference.project(*p).d_m)
                .collect(),
        )
    };
    let mut markings_y_m = Vec::with_capacity(order.len() + 1);
    if let Some(&first) = order.first() {
        markings_y_m.push(bound_offset(first, true));
    }
    markings_y_m.extend(order.iter().map(|&c| bound_offset(c, false)));
    Ok(Lanes {
        reference,
        lanelets,
        lane_of,
        centres_y_m,
        markings_y_m,
    })
}

impl Lanes {
    /// Lane of a world point: the lanelet holding it, else the lane whose centre offset is
    /// nearest to the point's.
    fn lane_at(&self, q: [f64; 2], d_m: f64) -> i16 {
        for (l, lane) in self.lanelets.iter().zip(&self.lane_of) {
            if let Some(lane) = lane
                && l.contains(q)
            {
                return *lane;
            }
        }
        let mut best = (f64::INFINITY, 0i16);
        for (k, c) in self.centres_y_m.iter().enumerate() {
            if (c - d_m).abs() < best.0 {
                best = ((c - d_m).abs(), k as i16);
            }
        }
        best.1
    }
}

/// One state as read, in world coordinates.
#[derive(Debug, Clone, Copy)]
struct RawState {
    step: i64,
    xy: [f64; 2],
    orientation_rad: f64,
    speed_mps: f64,
    accel_mps2: Option<f64>,
}

fn read_state(ctx: &Ctx, node: Node, old_layout: bool, dt_s: f64) -> Result<RawState> {
    let pos = ctx.child(node, "position")?;
    let xy = match child(pos, "point") {
        Some(p) => ctx.point(p)?,
        None => {
            let what = pos
                .children()
                .find(Node::is_element)
                .map_or("nothing".to_owned(), |c| {
                    format!("`<{}>`", c.tag_name().name())
                });
            return Err(ctx.err(
                pos,
                format!("holds {what}; only a `<point>` position is supported"),
            ));
        }
    };
    let time = ctx.required_exact(node, "time")?;
    let step_f = if old_layout { time / dt_s } else { time };
    let step = step_f.round();
    if !(0.0..=MAX_TIME_STEP).contains(&step) {
        let time_node = child(node, "time").unwrap_or(node);
        return Err(ctx.err(
            time_node,
            format!("time step {step} is outside 0..={MAX_TIME_STEP} (a scenario of at most {MAX_TIME_STEP} steps)"),
        ));
    }
    if (step_f - step).abs() > 1e-3 {
        let time_node = child(node, "time").unwrap_or(node);
        return Err(ctx.err(
            time_node,
            if old_layout {
                format!("time {time} s is not a whole number of timeStepSize {dt_s} s")
            } else {
                format!("time {time} is not an integer time step")
            },
        ));
    }
    Ok(RawState {
        step: step as i64,
        xy,
        orientation_rad: ctx.required_exact(node, "orientation")?,
        speed_mps: ctx.required_exact(node, "velocity")?,
        accel_mps2: ctx.exact(node, "acceleration")?,
    })
}

/// What kind of obstacle an element is.
enum Obstacle<'a, 'i> {
    /// A dynamic obstacle with its state elements in time order and its shape.
    Trajectory {
        node: Node<'a, 'i>,
        states: Vec<Node<'a, 'i>>,
    },
    SetBased,
    Other,
}

fn classify<'a, 'i>(ctx: &Ctx, node: Node<'a, 'i>, old_layout: bool) -> Result<Obstacle<'a, 'i>> {
    let name = node.tag_name().name();
    let dynamic = if old_layout {
        if name != "obstacle" {
            return Ok(Obstacle::Other);
        }
        let role = ctx.child(node, "role")?;
        role.text().map(str::trim) == Some("dynamic")
    } else {
        match name {
            "dynamicObstacle" => true,
            "staticObstacle" | "environmentObstacle" | "phantomObstacle" => false,
            _ => return Ok(Obstacle::Other),
        }
    };
    if !dynamic {
        return Ok(Obstacle::Other);
    }
    if child(node, "occupancySet").is_some() {
        return Ok(Obstacle::SetBased);
    }
    let mut states: Vec<Node> = Vec::new();
    if !old_layout {
        states.push(ctx.child(node, "initialState")?);
    }
    match child(node, "trajectory") {
        Some(t) => states.extend(children(t, "state")),
        None if old_layout => return Err(ctx.err(node, "missing `<trajectory>`")),
        None => {}
    }
    Ok(Obstacle::Trajectory { node, states })
}

/// Most points at which a chain's offset from the reference line is sampled (one per metre
/// up to this, so 10 km of lane).
const MAX_OFFSET_SAMPLES: usize = 10_000;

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
    let dt_s: f64 = dt_text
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
    let ratio = step_s / dt_s;
    let resample_to =
        ((ratio - ratio.round()).abs() > 1e-6 || ratio.round() < 1.0).then_some(step_s);
    let out_dt_s = resample_to.unwrap_or(dt_s);
    let filter = smoothing_cutoff_hz
        .filter(|&fc| fc < 0.5 / out_dt_s)
        .map(|fc| Butterworth1::new(fc, 1.0 / out_dt_s));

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
            let st = read_state(&ctx, *s, old_layout, dt_s)?;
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
        let built = build_tracks(id, size, &raw, &lanes, dt_s, resample_to, filter.as_ref());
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
        frame_rate_hz: 1.0 / out_dt_s,
        carriageways: vec![Carriageway {
            direction: 0,
            lane_centres_y_m: lanes.centres_y_m.clone(),
            markings_y_m: lanes.markings_y_m.clone(),
        }],
        tracks,
    };
    Ok((recording, stats))
}

/// Road-frame values of one state: position, velocity and (if recorded) acceleration.
fn to_road(lanes: &Lanes, s: &RawState) -> ([f64; 6], bool, i16) {
    let p = lanes.reference.project(s.xy);
    let rel = s.orientation_rad - p.heading_rad;
    let (sin, cos) = rel.sin_cos();
    let a = s.accel_mps2.unwrap_or(0.0);
    (
        [
            p.s_m,
            p.d_m,
            s.speed_mps * cos,
            s.speed_mps * sin,
            a * cos,
            a * sin,
        ],
        s.accel_mps2.is_some(),
        lanes.lane_at(s.xy, p.d_m),
    )
}

/// Splits an obstacle's states at time gaps, converts them to the road frame, resamples if
/// asked and builds the tracks.
fn build_tracks(
    id: i64,
    size: VehicleSize,
    raw: &[RawState],
    lanes: &Lanes,
    dt_s: f64,
    resample_to: Option<f64>,
    filter: Option<&Butterworth1>,
) -> Vec<RecordedTrack> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=raw.len() {
        if i < raw.len() && raw[i].step == raw[i - 1].step + 1 {
            continue;
        }
        let seg = &raw[start..i];
        start = i;
        let conv: Vec<([f64; 6], bool, i16)> = seg.iter().map(|s| to_road(lanes, s)).collect();
        let times: Vec<f64> = seg.iter().map(|s| s.step as f64 * dt_s).collect();
        let (first_frame, values, lane, out_dt) = match resample_to {
            None => (
                seg[0].step,
                conv.iter().map(|c| c.0).collect::<Vec<_>>(),
                conv.iter().map(|c| c.2).collect::<Vec<_>>(),
                dt_s,
            ),
            Some(step) => {
                let (Some(&t_first), Some(&t_last)) = (times.first(), times.last()) else {
                    continue;
                };
                let k0 = (t_first / step - 1e-9).ceil() as i64;
                let k1 = (t_last / step + 1e-9).floor() as i64;
                if k1 < k0 {
                    continue;
                }
                let mut values = Vec::new();
                let mut lane = Vec::new();
                for k in k0..=k1 {
                    let t = k as f64 * step;
                    let j = times
                        .partition_point(|&x| x <= t)
                        .clamp(1, times.len().max(2) - 1);
                    let j = j.min(times.len() - 1);
                    let (a, b) = if times.len() == 1 { (0, 0) } else { (j - 1, j) };
                    let w = if a == b {
                        0.0
                    } else {
                        ((t - times[a]) / (times[b] - times[a])).clamp(0.0, 1.0)
                    };
                    let mut v = [0.0; 6];
                    for (c, vc) in v.iter_mut().enumerate() {
                        *vc = conv[a].0[c] + w * (conv[b].0[c] - conv[a].0[c]);
                    }
                    values.push(v);
                    lane.push(if w < 0.5 { conv[a].2 } else { conv[b].2 });
                }
                (k0, values, lane, step)
            }
        };
        let x: Vec<f64> = values.iter().map(|v| v[0]).collect();
        let y: Vec<f64> = values.iter().map(|v| v[1]).collect();
        let all_accel = conv.iter().all(|c| c.1);
        let mut recorded: Vec<[f64; 4]> = values.iter().map(|v| [v[2], v[3], v[4], v[5]]).collect();
        if !all_accel {
            let vx: Vec<f64> = recorded.iter().map(|r| r[0]).collect();
            let vy: Vec<f64> = recorded.iter().map(|r| r[1]).collect();
            let ax = crate::filter::derivative(&vx, out_dt);
            let ay = crate::filter::derivative(&vy, out_dt);
            for (k, r) in recorded.iter_mut().enumerate() {
                r[2] = ax[k];
                r[3] = ay[k];
            }
        }
        out.push(RecordedTrack {
            track_id: id,
            carriageway: 0,
            first_frame,
            size,
            states: states_from_positions(x, y, Some(&recorded), filter, out_dt),
            lane,
        });
    }
    out
}
