//! A road frame that follows a curved reference line (a lane's centre line): a point's
//! longitudinal coordinate is the arc length `s` of its closest point on the line, its lateral
//! coordinate the signed distance `d` from the line, positive to the left of the direction of
//! travel. On a straight line this is a rotation and translation; on a curve, lanes parallel to
//! the reference line keep a constant `d`, which a rotated straight frame cannot give.

/// A polyline in world coordinates with cumulative arc lengths; the first and last segments are
/// extended beyond the ends, so points before the start get a negative `s` and points after
/// the end an `s` beyond the length.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadLine {
    points: Vec<[f64; 2]>,
    /// Arc length at each point, m.
    cum_s_m: Vec<f64>,
}

/// A point in the road frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadPoint {
    /// Arc length along the reference line, m.
    pub s_m: f64,
    /// Signed distance from the line, left positive, m.
    pub d_m: f64,
    /// Heading of the reference line at the projection, rad (world frame, counter-clockwise
    /// from the world x axis).
    pub heading_rad: f64,
}

impl RoadLine {
    /// Builds the line from its points; consecutive duplicates are dropped. `None` with fewer
    /// than two distinct points.
    pub fn new(points: &[[f64; 2]]) -> Option<Self> {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for p in points {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return None;
            }
            if pts
                .last()
                .is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) > 1e-9)
            {
                pts.push(*p);
            }
        }
        if pts.len() < 2 {
            return None;
        }
        let mut cum = Vec::with_capacity(pts.len());
        cum.push(0.0);
        for w in pts.windows(2) {
            let last = cum.last().copied().unwrap_or(0.0);
            cum.push(last + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
        }
        Some(Self {
            points: pts,
            cum_s_m: cum,
        })
    }

    /// Total arc length, m.
    pub fn length_m(&self) -> f64 {
        self.cum_s_m.last().copied().unwrap_or(0.0)
    }

    /// The points of the line.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Projects a world point onto the line: the closest point over all segments (the first and
    /// last extended to infinity), its arc length and the signed offset.
    pub fn project(&self, q: [f64; 2]) -> RoadPoint {
        let n = self.points.len() - 1;
        let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[i + 1]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len = ex.hypot(ey);
            let (ux, uy) = (ex / len, ey / len);
            let (qx, qy) = (q[0] - a[0], q[1] - a[1]);
            let mut t = qx * ux + qy * uy;
            if i > 0 {
                t = t.max(0.0);
            }
            if i + 1 < n {
                t = t.min(len);
            }
            let (px, py) = (qx - t * ux, qy - t * uy);
            let dist2 = px * px + py * py;
            if dist2 < best.0 - 1e-12 {
                // Left of the direction of travel is positive: the z component of u x (q - p).
                let d = ux * py - uy * px;
                best = (dist2, self.cum_s_m[i] + t, d, uy.atan2(ux));
            }
        }
        RoadPoint {
            s_m: best.1,
            d_m: best.2,
            heading_rad: best.3,
        }
    }

    /// The world point at arc length `s_m` and offset `d_m` (the inverse of [`Self::project`]
    /// for points whose closest segment is the one holding `s_m`).
    pub fn to_world(&self, s_m: f64, d_m: f64) -> [f64; 2] {
        let n = self.points.len() - 1;
        let i = match self.cum_s_m.partition_point(|&c| c <= s_m) {
            0 => 0,
            k => (k - 1).min(n - 1),
        };
        let (a, b) = (self.points[i], self.points[i + 1]);
        let len = self.cum_s_m[i + 1] - self.cum_s_m[i];
        let (ux, uy) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
        let t = s_m - self.cum_s_m[i];
        [a[0] + t * ux - d_m * uy, a[1] + t * uy + d_m * ux]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn straight_diagonal_line_is_a_rotation() {
        // Along (1, 1)/sqrt 2 from the origin: (3, 1) is 2 sqrt 2 along and sqrt 2 to the right.
        let l = RoadLine::new(&[[0.0, 0.0], [10.0, 10.0]]).unwrap();
        let p = l.project([3.0, 1.0]);
        assert!(close(p.s_m, 2.0 * 2f64.sqrt()), "{p:?}");
        assert!(close(p.d_m, -(2f64.sqrt())), "{p:?}");
        assert!(close(p.heading_rad, std::f64::consts::FRAC_PI_4));
    }

    #[test]
    fn l_shaped_line_by_hand() {
        // East 10 m, then north 10 m.
        let l = RoadLine::new(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]).unwrap();
        assert!(close(l.length_m(), 20.0));
        let p = l.project([5.0, 1.0]);
        assert!(close(p.s_m, 5.0) && close(p.d_m, 1.0), "{p:?}");
        // On the northward leg, east of it is to the right.
        let p = l.project([11.0, 5.0]);
        assert!(close(p.s_m, 15.0) && close(p.d_m, -1.0), "{p:?}");
        // West of it (inside the bend) is to the left.
        let p = l.project([8.0, 7.0]);
        assert!(close(p.s_m, 17.0) && close(p.d_m, 2.0), "{p:?}");
        // Beyond both ends the end segments extend.
        let p = l.project([10.5, 13.0]);
        assert!(close(p.s_m, 23.0) && close(p.d_m, -0.5), "{p:?}");
        let p = l.project([-2.0, 0.5]);
        assert!(close(p.s_m, -2.0) && close(p.d_m, 0.5), "{p:?}");
    }

    #[test]
    fn circle_arc_keeps_a_constant_offset() {
        // A quarter circle of radius 100 m, counter-clockwise (turning left), 1000 chords.
        let r = 100.0;
        let pts: Vec<[f64; 2]> = (0..=1000)
            .map(|k| {
                let a = std::f64::consts::FRAC_PI_2 * k as f64 / 1000.0;
                [r * a.sin(), r - r * a.cos()]
            })
            .collect();
        let l = RoadLine::new(&pts).unwrap();
        // 3.5 m outside the curve (to the right) at 30 degrees: s = r * pi/6, d = -3.5.
        let a = std::f64::consts::PI / 6.0;
        let q = [(r + 3.5) * a.sin(), r - (r + 3.5) * a.cos()];
        let p = l.project(q);
        assert!((p.s_m - r * a).abs() < 0.01, "{p:?}");
        assert!((p.d_m + 3.5).abs() < 1e-3, "{p:?}");
        assert!((p.heading_rad - a).abs() < 2e-3, "{p:?}");
        // to_world inverts the projection.
        let w = l.to_world(p.s_m, p.d_m);
        assert!((w[0] - q[0]).hypot(w[1] - q[1]) < 1e-6, "{w:?} {q:?}");
    }

    #[test]
    fn degenerate_lines_are_refused() {
        assert!(RoadLine::new(&[[1.0, 1.0]]).is_none());
        assert!(RoadLine::new(&[[1.0, 1.0], [1.0, 1.0]]).is_none());
        assert!(RoadLine::new(&[[0.0, 0.0], [f64::NAN, 1.0]]).is_none());
    }
}
