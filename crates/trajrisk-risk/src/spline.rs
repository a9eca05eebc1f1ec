//! Piecewise cubic splines through predicted positions (eqs. 15-16).
//!
//! End conditions: the start velocity is clamped to the vehicle's current velocity, the end is
//! "not-a-knot" (the third derivative is continuous at the last interior knot). The initial
//! acceleration is deliberately not imposed as well: with the velocity that over-determines the
//! first segment, and propagating both through the knots amplifies any inconsistency
//! (by about 3.7x per knot). With a single segment the spline is the quadratic through both
//! points with the given start velocity.

/// A planar spline over uniformly spaced knots `t = 0, step_s, 2 step_s, ...` (s since t0).
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline2 {
    step_s: f64,
    /// Per segment and coordinate, the coefficients of `p(s) = c0 + c1 s + c2 s² + c3 s³` in
    /// the local time `s` (s) since the segment's start.
    coeffs: Vec<[[f64; 4]; 2]>,
}

impl CubicSpline2 {
    /// The spline through `points_m[0]` at t = 0, `points_m[k]` at t = k `step_s`, with velocity
    /// `start_velocity_mps` at t = 0. Needs at least two points.
    ///
    /// ```
    /// use trajrisk_risk::spline::CubicSpline2;
    /// let pts = [[0.0, 0.0], [2.0, 0.1], [4.0, 0.4], [6.0, 0.9]];
    /// let s = CubicSpline2::new(1.0, &pts, [2.0, 0.0]).unwrap();
    /// assert!((s.position_m(2.0)[1] - 0.4).abs() < 1e-12);
    /// assert!((s.velocity_mps(0.0)[0] - 2.0).abs() < 1e-12);
    /// ```
    pub fn new(step_s: f64, points_m: &[[f64; 2]], start_velocity_mps: [f64; 2]) -> Option<Self> {
        let n = points_m.len().checked_sub(1)?; // segments
        if n == 0 || step_s.is_nan() || step_s <= 0.0 {
            return None;
        }
        let slopes = solve_slopes(step_s, points_m, start_velocity_mps);
        let coeffs = (0..n)
            .map(|k| {
                std::array::from_fn(|dim| {
                    let (p0, p1) = (points_m[k][dim], points_m[k + 1][dim]);
                    hermite(step_s, p0, p1, slopes[k][dim], slopes[k + 1][dim])
                })
            })
            .collect();
        Some(Self { step_s, coeffs })
    }

    /// Time covered, s.
    pub fn duration_s(&self) -> f64 {
        self.step_s * self.coeffs.len() as f64
    }

    /// Segment index and local time of `t_s` (clamped to the spline's span).
    #[inline]
    fn locate(&self, t_s: f64) -> (usize, f64) {
        let t = t_s.clamp(0.0, self.duration_s());
        let k = ((t / self.step_s) as usize).min(self.coeffs.len() - 1);
        (k, t - k as f64 * self.step_s)
    }

    /// Position at `t_s`, m.
    #[inline]
    pub fn position_m(&self, t_s: f64) -> [f64; 2] {
        let (k, s) = self.locate(t_s);
        let c = &self.coeffs[k];
        [horner(&c[0], s), horner(&c[1], s)]
    }

    /// Velocity at `t_s`, m/s.
    #[inline]
    pub fn velocity_mps(&self, t_s: f64) -> [f64; 2] {
        let (k, s) = self.locate(t_s);
        let c = &self.coeffs[k];
        [d1(&c[0], s), d1(&c[1], s)]
    }

    /// Position (m) and velocity (m/s) at `t_s`.
    #[inline]
    pub fn position_velocity(&self, t_s: f64) -> ([f64; 2], [f64; 2]) {
        let (k, s) = self.locate(t_s);
        let c = &self.coeffs[k];
        (
            [horner(&c[0], s), horner(&c[1], s)],
            [d1(&c[0], s), d1(&c[1], s)],
        )
    }

    /// Acceleration at `t_s`, m/s² (piecewise linear in time).
    pub fn acceleration_mps2(&self, t_s: f64) -> [f64; 2] {
        let (k, s) = self.locate(t_s);
        let c = &self.coeffs[k];
        [d2(&c[0], s), d2(&c[1], s)]
    }

    /// An upper bound of |acceleration| over `[t_a, t_b]`, m/s².
    pub fn accel_bound_mps2(&self, t_a: f64, t_b: f64) -> f64 {
        let [ax, ay] = self.accel_bounds_mps2(t_a, t_b);
        (ax * ax + ay * ay).sqrt()
    }

    /// Upper bounds of |a_x| and |a_y| over `[t_a, t_b]`, m/s².
    ///
    /// The acceleration is linear on each segment, so per coordinate its largest magnitude is
    /// at a segment end or at `t_a`, `t_b`.
    pub fn accel_bounds_mps2(&self, t_a: f64, t_b: f64) -> [f64; 2] {
        let (ka, _) = self.locate(t_a);
        let (kb, _) = self.locate(t_b);
        let (mut ax, mut ay) = (0.0f64, 0.0f64);
        for k in ka..=kb {
            let start = k as f64 * self.step_s;
            let s0 = (t_a - start).clamp(0.0, self.step_s);
            let s1 = (t_b - start).clamp(0.0, self.step_s);
            let c = &self.coeffs[k];
            for s in [s0, s1] {
                ax = ax.max(d2(&c[0], s).abs());
                ay = ay.max(d2(&c[1], s).abs());
            }
        }
        [ax, ay]
    }
}

/// Slopes at the knots, both coordinates at once: `m[0] = v0`; C² continuity at interior
/// knots; not-a-knot at the last interior knot. Tridiagonal, solved by the Thomas algorithm;
/// the matrix is the same for both coordinates, so its elimination is done once.
fn solve_slopes(h: f64, p: &[[f64; 2]], v0: [f64; 2]) -> Vec<[f64; 2]> {
    let n = p.len() - 1;
    let d: Vec<[f64; 2]> = p
        .windows(2)
        .map(|w| std::array::from_fn(|i| (w[1][i] - w[0][i]) / h))
        .collect();
    let mut m = vec![[0.0; 2]; n + 1];
    m[0] = v0;
    if n == 1 {
        // Quadratic: zero third derivative.
        m[1] = std::array::from_fn(|i| 2.0 * d[0][i] - v0[i]);
        return m;
    }
    // Unknowns m[1..=n]. Rows k = 1..n-1: m[k-1] + 4 m[k] + m[k+1] = 3 (d[k-1] + d[k]).
    // Last row (not-a-knot at knot n-1, combined with row n-1): 4 m[n-1] + 2 m[n] = d[n-2] + 5 d[n-1].
    // Sub-diagonal 1 (4 in the last row), diagonal 4 (2 in the last row), super-diagonal 1.
    let sub = |k: usize| if k == n { 4.0 } else { 1.0 };
    let mut diag = vec![4.0f64; n + 1];
    diag[n] = 2.0;
    let mut rhs = vec![[0.0f64; 2]; n + 1];
    for k in 1..n {
        rhs[k] = std::array::from_fn(|i| 3.0 * (d[k - 1][i] + d[k][i]));
    }
    for i in 0..2 {
        rhs[1][i] -= v0[i]; // m[0] is known
        rhs[n][i] = d[n - 2][i] + 5.0 * d[n - 1][i];
    }
    // Forward elimination from row 1.
    for k in 2..=n {
        let w = sub(k) / diag[k - 1];
        diag[k] -= w;
        let above = rhs[k - 1];
        rhs[k] = std::array::from_fn(|i| rhs[k][i] - w * above[i]);
    }
    m[n] = std::array::from_fn(|i| rhs[n][i] / diag[n]);
    for k in (1..n).rev() {
        let below = m[k + 1];
        m[k] = std::array::from_fn(|i| (rhs[k][i] - below[i]) / diag[k]);
    }
    m
}

/// Cubic through `(0, p0)`, `(h, p1)` with slopes `m0`, `m1`, as power-basis coefficients.
fn hermite(h: f64, p0: f64, p1: f64, m0: f64, m1: f64) -> [f64; 4] {
    let d = (p1 - p0) / h;
    [
        p0,
        m0,
        (3.0 * d - 2.0 * m0 - m1) / h,
        (m0 + m1 - 2.0 * d) / (h * h),
    ]
}

#[inline]
fn horner(c: &[f64; 4], s: f64) -> f64 {
    c[0] + s * (c[1] + s * (c[2] + s * c[3]))
}

#[inline]
fn d1(c: &[f64; 4], s: f64) -> f64 {
    c[1] + s * (2.0 * c[2] + 3.0 * s * c[3])
}

#[inline]
fn d2(c: &[f64; 4], s: f64) -> f64 {
    2.0 * c[2] + 6.0 * s * c[3]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<[f64; 2]> {
        (0..=25)
            .map(|k| {
                let t = 0.2 * k as f64;
                [
                    30.0 * t + 0.3 * t * t,
                    2.0 + 4.0 * (0.5 - 0.5 * (0.6 * t).cos()),
                ]
            })
            .collect()
    }

    #[test]
    fn passes_through_every_point_with_start_velocity() {
        let pts = points();
        let s = CubicSpline2::new(0.2, &pts, [30.0, 0.0]).unwrap();
        for (k, p) in pts.iter().enumerate() {
            let q = s.position_m(0.2 * k as f64);
            assert!(
                (q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9,
                "knot {k}"
            );
        }
        let v = s.velocity_mps(0.0);
        assert!((v[0] - 30.0).abs() < 1e-12 && v[1].abs() < 1e-12);
        assert!((s.duration_s() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn is_c2_at_interior_knots_and_not_a_knot_at_the_end() {
        let pts = points();
        let s = CubicSpline2::new(0.2, &pts, [30.0, 0.0]).unwrap();
        for k in 1..25 {
            let t = 0.2 * k as f64;
            let (l, r) = (&s.coeffs[k - 1], &s.coeffs[k]);
            for dim in 0..2 {
                assert!(
                    (d1(&l[dim], 0.2) - d1(&r[dim], 0.0)).abs() < 1e-9,
                    "C1 at {t}"
                );
                assert!(
                    (d2(&l[dim], 0.2) - d2(&r[dim], 0.0)).abs() < 1e-8,
                    "C2 at {t}"
                );
            }
        }
        for dim in 0..2 {
            assert!((s.coeffs[23][dim][3] - s.coeffs[24][dim][3]).abs() < 1e-8);
        }
    }

    #[test]
    fn reproduces_a_cubic_exactly() {
        // A cubic satisfies every condition, so the spline must be that cubic.
        let f = |t: f64| 1.0 + 3.0 * t - 0.5 * t * t + 0.2 * t * t * t;
        let pts: Vec<[f64; 2]> = (0..=6)
            .map(|k| [f(0.5 * k as f64), -f(0.5 * k as f64)])
            .collect();
        let s = CubicSpline2::new(0.5, &pts, [3.0, -3.0]).unwrap();
        for k in 0..=30 {
            let t = 0.1 * k as f64;
            assert!((s.position_m(t)[0] - f(t)).abs() < 1e-10);
            assert!((s.position_m(t)[1] + f(t)).abs() < 1e-10);
        }
        // Two segments: a single cubic through three points.
        let s = CubicSpline2::new(0.5, &pts[..3], [3.0, -3.0]).unwrap();
        assert!((s.position_m(0.75)[0] - f(0.75)).abs() < 1e-10);
    }

    #[test]
    fn single_segment_is_the_quadratic() {
        let s = CubicSpline2::new(1.0, &[[0.0, 0.0], [3.0, 1.0]], [2.0, 0.0]).unwrap();
        // x = 2 t + t², y = t²
        assert!((s.position_m(0.5)[0] - 1.25).abs() < 1e-12);
        assert!((s.position_m(0.5)[1] - 0.25).abs() < 1e-12);
        assert!(CubicSpline2::new(1.0, &[[0.0, 0.0]], [0.0, 0.0]).is_none());
    }

    #[test]
    fn accel_bound_covers_dense_samples() {
        let s = CubicSpline2::new(0.2, &points(), [30.0, 0.0]).unwrap();
        for k in 0..50 {
            let (ta, tb) = (0.1 * k as f64, 0.1 * (k + 1) as f64);
            let bound = s.accel_bound_mps2(ta, tb);
            for j in 0..=20 {
                let a = s.acceleration_mps2(ta + (tb - ta) * j as f64 / 20.0);
                assert!(a[0].hypot(a[1]) <= bound + 1e-9);
            }
        }
    }
}
