//! Oriented bounding boxes and the pairwise queries on them.
//!
//! Geometry is kept apart from motion: an [`Obb`] is a pose (centre and unit heading axis) plus
//! half extents, and the queries are free functions named after the shapes they take.
//!
//! Sign conventions: [`separation_obb_obb`] is positive when the boxes are disjoint (a lower
//! bound on their distance) and zero or negative when they touch or overlap; boxes are closed
//! sets, so touching boxes intersect.

/// A rectangle in the road frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Centre, road frame, m.
    pub centre_m: [f64; 2],
    /// Unit vector along the box's length (its heading), road frame.
    pub axis: [f64; 2],
    /// Half the length (along `axis`), m.
    pub half_length_m: f64,
    /// Half the width (across `axis`), m.
    pub half_width_m: f64,
}

impl Obb {
    /// A box of `length_m` x `width_m` centred at `centre_m` with heading `heading_rad`
    /// (counter-clockwise from the road's x axis).
    ///
    /// ```
    /// use trajrisk_risk::obb::Obb;
    /// let b = Obb::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 4.0, 2.0);
    /// assert!((b.corners()[0][1] - 2.0).abs() < 1e-12); // the length now points along y
    /// ```
    pub fn new(centre_m: [f64; 2], heading_rad: f64, length_m: f64, width_m: f64) -> Self {
        let (s, c) = heading_rad.sin_cos();
        Self::from_axis(centre_m, [c, s], length_m, width_m)
    }

    /// A box whose heading is the unit vector `axis`.
    pub fn from_axis(centre_m: [f64; 2], axis: [f64; 2], length_m: f64, width_m: f64) -> Self {
        debug_assert!(
            (axis[0].hypot(axis[1]) - 1.0).abs() < 1e-9,
            "axis must be a unit vector"
        );
        Self {
            centre_m,
            axis,
            half_length_m: 0.5 * length_m,
            half_width_m: 0.5 * width_m,
        }
    }

    /// The four corners, counter-clockwise: front-left, rear-left, rear-right, front-right
    /// with respect to the heading.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let [c, s] = self.axis;
        let (l, w) = (self.half_length_m, self.half_width_m);
        let [x, y] = self.centre_m;
        let corner = |a: f64, b: f64| [x + a * l * c - b * w * s, y + a * l * s + b * w * c];
        [
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
        ]
    }

    /// Radius of the circumscribed circle, m.
    pub fn circumradius_m(&self) -> f64 {
        self.half_length_m.hypot(self.half_width_m)
    }
}

/// The gaps between the projections of two boxes on the separating-axis candidates
/// (a's length axis, a's width axis, b's length axis, b's width axis), in metres; negative
/// where the projections overlap. Also returns the relative pose used by callers that need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGaps {
    /// Gaps on a's length axis, a's width axis, b's length axis, b's width axis, m.
    pub gaps_m: [f64; 4],
    /// The separating-axis candidates as unit vectors in the road frame, same order.
    pub axes: [[f64; 2]; 4],
    /// Signed projections of the centre offset (b's centre minus a's) on the axes, m.
    pub offsets_m: [f64; 4],
}

impl AxisGaps {
    /// The largest of the four gaps: at most a tolerance means no axis separates the boxes.
    #[inline]
    pub fn max_gap_m(&self) -> f64 {
        let g = self.gaps_m;
        g[0].max(g[1]).max(g[2].max(g[3]))
    }

    /// How fast the projections approach along axis `k` under the relative velocity `v_rel`
    /// of b against a (m/s, 0 when they separate).
    #[inline]
    pub fn closing_speed(&self, k: usize, v_rel: [f64; 2]) -> f64 {
        let l = self.axes[k];
        let v = v_rel[0] * l[0] + v_rel[1] * l[1];
        // b is on the side sign(offset) of a along l; it closes in when its relative velocity
        // points the other way.
        if self.offsets_m[k] >= 0.0 {
            (-v).max(0.0)
        } else {
            v.max(0.0)
        }
    }
}

/// Projection gaps of `b` against `a` on the four candidate axes (see [`AxisGaps`]).
#[inline]
pub fn axis_gaps_obb_obb(a: &Obb, b: &Obb) -> AxisGaps {
    let [ca, sa] = a.axis;
    let [cb, sb] = b.axis;
    // b's axis in a's frame.
    let c = ca * cb + sa * sb;
    let s = ca * sb - sa * cb;
    let dx = b.centre_m[0] - a.centre_m[0];
    let dy = b.centre_m[1] - a.centre_m[1];
    // Centre offset in a's frame.
    let tx = ca * dx + sa * dy;
    let ty = -sa * dx + ca * dy;
    let (ac, as_) = (c.abs(), s.abs());
    let (la, wa, lb, wb) = (
        a.half_length_m,
        a.half_width_m,
        b.half_length_m,
        b.half_width_m,
    );
    let (t2, t3) = (tx * c + ty * s, ty * c - tx * s);
    let g0 = tx.abs() - (la + lb * ac + wb * as_);
    let g1 = ty.abs() - (wa + lb * as_ + wb * ac);
    let g2 = t2.abs() - (lb + la * ac + wa * as_);
    let g3 = t3.abs() - (wb + la * as_ + wa * ac);
    AxisGaps {
        gaps_m: [g0, g1, g2, g3],
        axes: [[ca, sa], [-sa, ca], [cb, sb], [-sb, cb]],
        offsets_m: [tx, ty, t2, t3],
    }
}

/// The largest projection gap over the four separating-axis candidates, m: positive exactly
/// when the boxes are disjoint, and never more than their distance.
///
/// ```
/// use trajrisk_risk::obb::{separation_obb_obb, Obb};
/// let a = Obb::new([0.0, 0.0], 0.0, 4.0, 2.0);
/// let b = Obb::new([10.0, 0.0], 0.0, 4.0, 2.0);
/// assert!((separation_obb_obb(&a, &b) - 6.0).abs() < 1e-12);
/// ```
#[inline]
pub fn separation_obb_obb(a: &Obb, b: &Obb) -> f64 {
    let g = axis_gaps_obb_obb(a, b).gaps_m;
    g[0].max(g[1]).max(g[2].max(g[3]))
}

/// Separating-axis test: true when the closed boxes share at least one point.
///
/// ```
/// use trajrisk_risk::obb::{intersects_obb_obb, Obb};
/// let a = Obb::new([0.0, 0.0], 0.0, 4.0, 2.0);
/// let touching = Obb::new([4.0, 0.0], 0.0, 4.0, 2.0);
/// let apart = Obb::new([4.5, 0.0], 0.3, 4.0, 2.0);
/// assert!(intersects_obb_obb(&a, &touching));
/// assert!(!intersects_obb_obb(&a, &apart));
/// ```
#[inline]
pub fn intersects_obb_obb(a: &Obb, b: &Obb) -> bool {
    separation_obb_obb(a, b) <= 0.0
}

/// Euclidean distance between two boxes, m (0 when they intersect).
///
/// Two disjoint convex polygons are closest at a vertex of one of them, so the distance is the
/// smallest distance from a corner of either box to the other box.
///
/// ```
/// use trajrisk_risk::obb::{distance_obb_obb, Obb};
/// let a = Obb::new([0.0, 0.0], 0.0, 4.0, 2.0);
/// let b = Obb::new([7.0, 6.0], 0.0, 4.0, 2.0); // 3 m ahead, 4 m to the left of a's corner
/// assert!((distance_obb_obb(&a, &b) - 5.0).abs() < 1e-12);
/// ```
pub fn distance_obb_obb(a: &Obb, b: &Obb) -> f64 {
    if intersects_obb_obb(a, b) {
        return 0.0;
    }
    corners_to_box_sq(b, a).min(corners_to_box_sq(a, b)).sqrt()
}

/// Distance between two boxes known to be disjoint (e.g. certified by a TTC search), m.
///
/// The corner-to-box distances of [`distance_obb_obb`] without its separating-axis test;
/// for intersecting boxes the result is meaningless.
pub fn distance_disjoint_obb_obb(a: &Obb, b: &Obb) -> f64 {
    let [ca, sa] = a.axis;
    let [cb, sb] = b.axis;
    let c = ca * cb + sa * sb;
    let s = ca * sb - sa * cb;
    let dx = b.centre_m[0] - a.centre_m[0];
    let dy = b.centre_m[1] - a.centre_m[1];
    // b's centre in a's frame, and a's centre in b's frame.
    let (tx, ty) = (ca * dx + sa * dy, ca * dy - sa * dx);
    let (ux, uy) = (-(tx * c + ty * s), -(ty * c - tx * s));
    let corner_sq = |px: f64, py: f64, hl: f64, hw: f64| {
        let u = (px.abs() - hl).max(0.0);
        let v = (py.abs() - hw).max(0.0);
        u * u + v * v
    };
    let mut best = f64::INFINITY;
    for (sl, sw) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        // Corner of b in a's frame: b's axes there are (c, s) and (-s, c).
        let (lb, wb) = (sl * b.half_length_m, sw * b.half_width_m);
        let px = tx + lb * c - wb * s;
        let py = ty + lb * s + wb * c;
        best = best.min(corner_sq(px, py, a.half_length_m, a.half_width_m));
        // Corner of a in b's frame: a's axes there are (c, -s) and (s, c).
        let (la, wa) = (sl * a.half_length_m, sw * a.half_width_m);
        let qx = ux + la * c + wa * s;
        let qy = uy - la * s + wa * c;
        best = best.min(corner_sq(qx, qy, b.half_length_m, b.half_width_m));
    }
    best.sqrt()
}

/// Smallest squared distance from a corner of `b` to the box `a`.
fn corners_to_box_sq(a: &Obb, b: &Obb) -> f64 {
    let [ca, sa] = a.axis;
    let mut best = f64::INFINITY;
    for p in b.corners() {
        let dx = p[0] - a.centre_m[0];
        let dy = p[1] - a.centre_m[1];
        let u = (ca * dx + sa * dy).abs() - a.half_length_m;
        let v = (-sa * dx + ca * dy).abs() - a.half_width_m;
        let (u, v) = (u.max(0.0), v.max(0.0));
        best = best.min(u * u + v * v);
    }
    best
}

/// Distance margins of `other` seen from `ego`: the gaps between the two boxes' projections on
/// the ego's own heading axis and lateral axis, m (0 where the projections overlap).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Gap along the ego's heading axis (MDM_x), m.
    pub longitudinal_m: f64,
    /// Gap along the ego's lateral axis (MDM_y), m.
    pub lateral_m: f64,
}

/// Longitudinal and lateral margins of `other` on the axes of `ego` (see [`Margins`]).
///
/// Their Euclidean norm never exceeds [`distance_obb_obb`], with equality for parallel boxes.
///
/// ```
/// use trajrisk_risk::obb::{margins_obb_obb, Obb};
/// let ego = Obb::new([0.0, 2.0], 0.0, 5.21, 2.04);
/// let beside = Obb::new([1.0, 6.0], 0.0, 5.21, 2.04); // adjacent lane, overlapping in x
/// let m = margins_obb_obb(&ego, &beside);
/// assert_eq!(m.longitudinal_m, 0.0);
/// assert!((m.lateral_m - (4.0 - 2.04)).abs() < 1e-12);
/// ```
#[inline]
pub fn margins_obb_obb(ego: &Obb, other: &Obb) -> Margins {
    let [ca, sa] = ego.axis;
    let [cb, sb] = other.axis;
    let c = (ca * cb + sa * sb).abs();
    let s = (ca * sb - sa * cb).abs();
    let dx = other.centre_m[0] - ego.centre_m[0];
    let dy = other.centre_m[1] - ego.centre_m[1];
    let tx = ca * dx + sa * dy;
    let ty = -sa * dx + ca * dy;
    let (lb, wb) = (other.half_length_m, other.half_width_m);
    Margins {
        longitudinal_m: (tx.abs() - (ego.half_length_m + lb * c + wb * s)).max(0.0),
        lateral_m: (ty.abs() - (ego.half_width_m + lb * s + wb * c)).max(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotated_box_corners_are_counter_clockwise() {
        let b = Obb::new([1.0, 1.0], 0.5, 4.0, 2.0);
        let p = b.corners();
        // Shoelace area: positive for counter-clockwise order, equal to length x width.
        let mut area2 = 0.0;
        for k in 0..4 {
            let (a, c) = (p[k], p[(k + 1) % 4]);
            area2 += a[0] * c[1] - c[0] * a[1];
        }
        assert!((area2 / 2.0 - 8.0).abs() < 1e-12);
    }

    #[test]
    fn separation_is_a_lower_bound_and_exact_when_aligned() {
        let a = Obb::new([0.0, 0.0], 0.0, 4.0, 2.0);
        let b = Obb::new([10.0, 0.5], 0.0, 4.0, 2.0);
        assert!((separation_obb_obb(&a, &b) - 6.0).abs() < 1e-12);
        assert!((distance_obb_obb(&a, &b) - 6.0).abs() < 1e-12);
        let c = Obb::new([8.0, 5.0], 0.7, 4.0, 2.0);
        assert!(separation_obb_obb(&a, &c) <= distance_obb_obb(&a, &c) + 1e-12);
    }

    #[test]
    fn overlapping_boxes_have_zero_distance_and_margins() {
        let a = Obb::new([0.0, 0.0], 0.0, 4.0, 2.0);
        let b = Obb::new([1.0, 0.5], 1.0, 4.0, 2.0);
        assert!(intersects_obb_obb(&a, &b));
        assert_eq!(distance_obb_obb(&a, &b), 0.0);
        let m = margins_obb_obb(&a, &b);
        assert_eq!((m.longitudinal_m, m.lateral_m), (0.0, 0.0));
    }

    #[test]
    fn cross_shaped_overlap_without_contained_corners_is_found() {
        // A long thin box across another: no corner of either lies inside the other.
        let a = Obb::new([0.0, 0.0], 0.0, 10.0, 1.0);
        let b = Obb::new([0.0, 0.0], std::f64::consts::FRAC_PI_2, 10.0, 1.0);
        assert!(intersects_obb_obb(&a, &b));
    }
}
