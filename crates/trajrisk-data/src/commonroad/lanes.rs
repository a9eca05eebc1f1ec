//! Lanes from lanelets: lanelets chained into lanes, the reference centre line of the road
//! frame, the lanes ordered from left to right, and the lane of a point.

use std::collections::HashMap;

use roxmltree::Node;

use super::xml::{Ctx, child, children};
use crate::error::Result;
use crate::roadframe::RoadLine;

/// Most points at which a chain's offset from the reference line is sampled (one per metre
/// up to this, so 10 km of lane).
const MAX_OFFSET_SAMPLES: usize = 10_000;

/// One lanelet as read.
#[derive(Debug)]
pub(super) struct Lanelet {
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

pub(super) fn read_lanelet(ctx: &Ctx, node: Node) -> Result<Lanelet> {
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
pub(super) struct Lanes {
    pub(super) reference: RoadLine,
    lanelets: Vec<Lanelet>,
    /// Ordered lane index per lanelet (`None`: a lanelet against the road's direction).
    lane_of: Vec<Option<i16>>,
    /// Lane centres' offsets, index 0 = leftmost, m.
    pub(super) centres_y_m: Vec<f64>,
    /// Marking offsets from left to right, m.
    pub(super) markings_y_m: Vec<f64>,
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
pub(super) fn build_lanes(ctx: &Ctx, root: Node, lanelets: Vec<Lanelet>) -> Result<Lanes> {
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
    pub(super) fn lane_at(&self, q: [f64; 2], d_m: f64) -> i16 {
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
