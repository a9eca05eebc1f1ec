//! Continuous TTC and minimum distance of boxes moving along sampled trajectories: poses
//! `(x, y, heading)` at common times `j dt` from any source (a planner's candidates, another
//! predictor, a recorded scenario), for callers such as the Python package that bring their
//! own trajectories instead of a [`Scene`](trajrisk_core::scene::Scene).
//!
//! Between two samples a box moves at constant velocity and turns at a constant rate
//! (linear interpolation of the centre and of the heading, the heading along the smaller
//! rotation that takes one box onto the next: boxes are symmetric, so a heading and its
//! opposite give the same box). That is the least a sampled trajectory says about the
//! instants between its samples.
//!
//! The TTC search is the one of [`crate::ttc`] (conservative advancement), with the bounds
//! of this motion: on a fixed unit axis `L` the gap between the boxes' projections shrinks over `h`
//! by at most `(closing speed along L) h + (r_a |w_a| + r_b |w_b|) h` (`r` circumradius, `w`
//! turn rate; no acceleration term, velocities being constant within a step). Whole stretches
//! are skipped with the largest relative speed and turn rates from the current sample to the
//! end; within a step that cannot be skipped the search advances by the certified safe
//! duration and, below `tolerance_s`, probes `tolerance_s` ahead, so a reported time is an
//! instant at which the boxes touch, at most `tolerance_s` after the first contact. Every
//! sample, the last one included, is an ordinary instant.

use rayon::prelude::*;

use crate::min_distance::min_distance_over_samples;
use crate::obb::{AxisGaps, Obb, axis_gaps_obb_obb, distance_disjoint_obb_obb};
use crate::track::TimeGrid;
use crate::ttc::{PairMotion, Probe, StepClock, TtcParams, first_contact};

/// Values per sample in [`SampledTrajectory::from_rows`]: x_m, y_m, heading_rad, length_m,
/// width_m.
pub const ROW_LEN: usize = 5;

/// The column names of a row, for messages.
pub const ROW_FIELDS: [&str; ROW_LEN] = ["x_m", "y_m", "heading_rad", "length_m", "width_m"];

/// Why sampled trajectories cannot be assessed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampledError {
    /// Fewer than two samples: no motion to search.
    #[error("needs at least 2 time steps, got {steps}")]
    TooFewSteps {
        /// Samples given.
        steps: usize,
    },
    /// The flat rows are not a whole number of rows.
    #[error(
        "{values} values are not a whole number of rows of {ROW_LEN} (x_m, y_m, heading_rad, length_m, width_m)"
    )]
    RowLength {
        /// Values given.
        values: usize,
    },
    /// A value is NaN or infinite.
    #[error("step {step}: {field} is {value} (must be finite)")]
    NotFinite {
        /// Sample index.
        step: usize,
        /// Column name.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A box dimension is zero or negative.
    #[error("step {step}: {field} = {value} m (must be positive)")]
    NonPositiveSize {
        /// Sample index.
        step: usize,
        /// Column name.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A box dimension changes along the trajectory.
    #[error(
        "step {step}: {field} = {value} m differs from step 0's {first} m (a box keeps its size)"
    )]
    SizeChanges {
        /// Sample index.
        step: usize,
        /// Column name.
        field: &'static str,
        /// The value at `step`.
        value: f64,
        /// The value at step 0.
        first: f64,
    },
    /// The time step is not a positive finite number.
    #[error("step_s = {step_s} s (must be positive and finite)")]
    TimeStep {
        /// The time step given, s.
        step_s: f64,
    },
    /// Two trajectories are not sampled at the same times.
    #[error(
        "trajectories sampled differently: {steps} steps of {step_s} s against {expected_steps} steps of {expected_step_s} s"
    )]
    Mismatch {
        /// Samples of the other trajectory.
        steps: usize,
        /// Its step, s.
        step_s: f64,
        /// Samples of the first trajectory.
        expected_steps: usize,
        /// Its step, s.
        expected_step_s: f64,
    },
}

/// A box of fixed size moving through sampled poses at `t_j = j step_s` (s since the first
/// sample), with the per-step velocities and turn rates of the interpolation in the module
/// docs.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledTrajectory {
    /// The sample times.
    grid: TimeGrid,
    /// Centres at the samples, m.
    centres_m: Vec<[f64; 2]>,
    /// Heading at the samples, rad (unwrapped: `heading[j + 1] = heading[j] + turn[j] dt`).
    headings_rad: Vec<f64>,
    /// Unit heading axes at the samples.
    axes: Vec<[f64; 2]>,
    /// Half extents along x and y of each sample's axis-aligned bounding box, m.
    aabb_half_m: Vec<[f64; 2]>,
    /// Velocity over step `[t_j, t_j+1]`, m/s (one fewer than the samples).
    velocities_mps: Vec<[f64; 2]>,
    /// Turn rate over step j, rad/s.
    turn_radps: Vec<f64>,
    /// Largest |turn rate| from step j to the end, rad/s.
    turn_ahead_radps: Vec<f64>,
    half_length_m: f64,
    half_width_m: f64,
    radius_m: f64,
}

impl SampledTrajectory {
    /// From row-major samples of `[x_m, y_m, heading_rad, length_m, width_m]` (see
    /// [`ROW_LEN`]); every value finite, the size positive and the same at every sample.
    ///
    /// ```
    /// use trajrisk_risk::sampled::SampledTrajectory;
    /// // Two samples 0.1 s apart, 3 m along x: 30 m/s.
    /// let t = SampledTrajectory::from_rows(&[0.0, 2.0, 0.0, 5.0, 2.0, 3.0, 2.0, 0.0, 5.0, 2.0], 0.1)?;
    /// assert_eq!(t.len(), 2);
    /// # Ok::<(), trajrisk_risk::sampled::SampledError>(())
    /// ```
    pub fn from_rows(rows: &[f64], step_s: f64) -> Result<Self, SampledError> {
        if !rows.len().is_multiple_of(ROW_LEN) {
            return Err(SampledError::RowLength { values: rows.len() });
        }
        let n = rows.len() / ROW_LEN;
        if n < 2 {
            return Err(SampledError::TooFewSteps { steps: n });
        }
        if !(step_s.is_finite() && step_s > 0.0) {
            return Err(SampledError::TimeStep { step_s });
        }
        for (step, row) in rows.chunks_exact(ROW_LEN).enumerate() {
            for (k, &value) in row.iter().enumerate() {
                if !value.is_finite() {
                    let field = ROW_FIELDS[k];
                    return Err(SampledError::NotFinite { step, field, value });
                }
            }
        }
        let (length_m, width_m) = (rows[3], rows[4]);
        for (k, first) in [(3, length_m), (4, width_m)] {
            let field = ROW_FIELDS[k];
            if first <= 0.0 {
                let value = first;
                return Err(SampledError::NonPositiveSize {
                    step: 0,
                    field,
                    value,
                });
            }
            for (step, row) in rows.chunks_exact(ROW_LEN).enumerate() {
                let value = row[k];
                if value != first {
                    return Err(SampledError::SizeChanges {
                        step,
                        field,
                        value,
                        first,
                    });
                }
            }
        }
        let poses: Vec<[f64; 3]> = rows
            .chunks_exact(ROW_LEN)
            .map(|r| [r[0], r[1], r[2]])
            .collect();
        Ok(Self::build(&poses, length_m, width_m, step_s))
    }

    fn build(poses: &[[f64; 3]], length_m: f64, width_m: f64, step_s: f64) -> Self {
        let n = poses.len();
        let inv_dt = 1.0 / step_s;
        let centres_m: Vec<[f64; 2]> = poses.iter().map(|p| [p[0], p[1]]).collect();
        let mut headings_rad = Vec::with_capacity(n);
        let mut turn_radps = Vec::with_capacity(n - 1);
        let mut heading = poses[0][2];
        headings_rad.push(heading);
        for w in poses.windows(2) {
            // The smaller rotation taking box j onto box j + 1 (a box and its turn by pi
            // are the same box): the difference reduced to [-pi/2, pi/2).
            let d = w[1][2] - w[0][2];
            let pi = std::f64::consts::PI;
            let d = d - pi * ((d + 0.5 * pi) / pi).floor();
            heading += d;
            headings_rad.push(heading);
            turn_radps.push(d * inv_dt);
        }
        let velocities_mps = centres_m
            .windows(2)
            .map(|w| [(w[1][0] - w[0][0]) * inv_dt, (w[1][1] - w[0][1]) * inv_dt])
            .collect();
        let mut turn_ahead_radps = vec![0.0; n - 1];
        let mut m = 0.0f64;
        for j in (0..n - 1).rev() {
            m = m.max(turn_radps[j].abs());
            turn_ahead_radps[j] = m;
        }
        let axes: Vec<[f64; 2]> = headings_rad
            .iter()
            .map(|h: &f64| {
                let (s, c) = h.sin_cos();
                [c, s]
            })
            .collect();
        let (hl, hw) = (0.5 * length_m, 0.5 * width_m);
        let aabb_half_m = axes
            .iter()
            .map(|&[c, s]| {
                let (c, s) = (c.abs(), s.abs());
                [hl * c + hw * s, hl * s + hw * c]
            })
            .collect();
        Self {
            grid: TimeGrid::from_steps(step_s, n - 1),
            centres_m,
            headings_rad,
            axes,
            aabb_half_m,
            velocities_mps,
            turn_radps,
            turn_ahead_radps,
            half_length_m: 0.5 * length_m,
            half_width_m: 0.5 * width_m,
            radius_m: 0.5 * length_m.hypot(width_m),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.centres_m.len()
    }

    /// Always false: a trajectory has at least two samples.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The time step, s.
    pub fn step_s(&self) -> f64 {
        self.grid.step_s()
    }

    /// Time of the last sample, s.
    pub fn horizon_s(&self) -> f64 {
        self.grid.horizon_s()
    }

    /// The box at sample `j`.
    #[inline]
    pub fn obb_at_sample(&self, j: usize) -> Obb {
        Obb {
            centre_m: self.centres_m[j],
            axis: self.axes[j],
            half_length_m: self.half_length_m,
            half_width_m: self.half_width_m,
        }
    }

    /// The box at `s` seconds after sample `j` (`0 <= s <= step_s`, j below the last sample).
    #[inline]
    fn obb_within_step(&self, j: usize, s: f64) -> Obb {
        let (c, v) = (self.centres_m[j], self.velocities_mps[j]);
        let (sin, cos) = (self.headings_rad[j] + self.turn_radps[j] * s).sin_cos();
        Obb {
            centre_m: [c[0] + v[0] * s, c[1] + v[1] * s],
            axis: [cos, sin],
            half_length_m: self.half_length_m,
            half_width_m: self.half_width_m,
        }
    }

    /// The box at time `t_s` (s since the first sample, clamped to the sampled span).
    pub fn obb_at(&self, t_s: f64) -> Obb {
        let last = self.len() - 1;
        let t = t_s.clamp(0.0, self.horizon_s());
        let j = ((t / self.step_s()) as usize).min(last - 1);
        self.obb_within_step(j, t - self.grid.time_s(j))
    }

    fn check_same_times(&self, other: &Self) -> Result<(), SampledError> {
        if other.grid != self.grid {
            return Err(SampledError::Mismatch {
                steps: other.len(),
                step_s: other.step_s(),
                expected_steps: self.len(),
                expected_step_s: self.step_s(),
            });
        }
        Ok(())
    }
}

/// What [`contact_sampled`] finds for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledContact {
    /// First contact time, s since the first sample; `None` when the boxes never touch over
    /// the sampled span.
    pub ttc_s: Option<f64>,
    /// Smallest box distance over the samples, m; 0 when the boxes touch at any instant.
    pub min_distance_m: f64,
}

/// First contact and minimum distance of `ego` and `other` (sampled at the same times).
///
/// ```
/// use trajrisk_risk::sampled::{SampledTrajectory, contact_sampled};
/// use trajrisk_risk::ttc::TtcParams;
/// // A 5 m car 20 m ahead, 10 m/s slower, over 3 s: bumpers meet after 1.5 s.
/// let rows = |x0: f64, v: f64| -> Vec<f64> {
///     (0..=30).flat_map(|j| [x0 + v * 0.1 * j as f64, 0.0, 0.0, 5.0, 2.0]).collect()
/// };
/// let ego = SampledTrajectory::from_rows(&rows(0.0, 30.0), 0.1)?;
/// let lead = SampledTrajectory::from_rows(&rows(20.0, 20.0), 0.1)?;
/// let c = contact_sampled(&ego, &lead, &TtcParams::default())?;
/// assert!((c.ttc_s.unwrap() - 1.5).abs() <= 1e-3);
/// assert_eq!(c.min_distance_m, 0.0);
/// # Ok::<(), trajrisk_risk::sampled::SampledError>(())
/// ```
pub fn contact_sampled(
    ego: &SampledTrajectory,
    other: &SampledTrajectory,
    params: &TtcParams,
) -> Result<SampledContact, SampledError> {
    ego.check_same_times(other)?;
    let mut scratch = (Vec::new(), Vec::new());
    Ok(contact_unchecked(ego, other, params, &mut scratch))
}

/// [`contact_sampled`] for every ego trajectory against every other: `egos.len() x
/// others.len()` results, row-major (ego first), computed in parallel over the egos.
pub fn contacts_sampled(
    egos: &[SampledTrajectory],
    others: &[SampledTrajectory],
    params: &TtcParams,
) -> Result<Vec<SampledContact>, SampledError> {
    if let Some(first) = egos.first().or(others.first()) {
        for t in egos.iter().chain(others) {
            first.check_same_times(t)?;
        }
    }
    let rows: Vec<Vec<SampledContact>> = egos
        .par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |scratch, ego| {
                others
                    .iter()
                    .map(|o| contact_unchecked(ego, o, params, scratch))
                    .collect()
            },
        )
        .collect();
    Ok(rows.into_iter().flatten().collect())
}

fn contact_unchecked(
    ego: &SampledTrajectory,
    other: &SampledTrajectory,
    params: &TtcParams,
    scratch: &mut (Vec<f64>, Vec<f64>),
) -> SampledContact {
    let pair = SampledPair::new(ego, other, params, &mut scratch.0);
    let ttc_s = first_contact(&pair, params, 0).0;
    let min_distance_m = if ttc_s.is_some() {
        0.0
    } else {
        min_distance_m(ego, other, &mut scratch.1)
    };
    SampledContact {
        ttc_s,
        min_distance_m,
    }
}

/// Smallest distance over the samples of two boxes that never touch, by the scan of
/// [`crate::min_distance`]: the distance between the boxes' axis-aligned bounding boxes is a
/// lower bound of theirs (equal for boxes along the axes, the common case on a highway).
fn min_distance_m(a: &SampledTrajectory, b: &SampledTrajectory, bound_sq: &mut Vec<f64>) -> f64 {
    bound_sq.clear();
    bound_sq.extend(
        a.centres_m
            .iter()
            .zip(&b.centres_m)
            .zip(a.aabb_half_m.iter().zip(&b.aabb_half_m))
            .map(|((p, q), (ha, hb))| {
                let gx = ((q[0] - p[0]).abs() - (ha[0] + hb[0])).max(0.0);
                let gy = ((q[1] - p[1]).abs() - (ha[1] + hb[1])).max(0.0);
                gx * gx + gy * gy
            }),
    );
    let start = (0..bound_sq.len())
        .min_by(|&i, &j| bound_sq[i].total_cmp(&bound_sq[j]))
        .unwrap_or(0);
    min_distance_over_samples(
        start,
        bound_sq[start],
        0.0,
        |j| bound_sq[j],
        |_| 0..bound_sq.len(),
        |j| distance_disjoint_obb_obb(&a.obb_at_sample(j), &b.obb_at_sample(j)),
    )
}

/// Two trajectories sampled at the same times, as the TTC search sees them.
struct SampledPair<'a> {
    a: &'a SampledTrajectory,
    b: &'a SampledTrajectory,
    tol_m: f64,
    /// Largest relative speed from each step to the end, squared, m²/s².
    rel_speed_sq_ahead: &'a [f64],
}

impl<'a> SampledPair<'a> {
    fn new(
        a: &'a SampledTrajectory,
        b: &'a SampledTrajectory,
        params: &TtcParams,
        rel_speed_sq_ahead: &'a mut Vec<f64>,
    ) -> Self {
        let last = a.len() - 1;
        rel_speed_sq_ahead.clear();
        rel_speed_sq_ahead.resize(last, 0.0);
        let mut m = 0.0f64;
        for j in (0..last).rev() {
            let (va, vb) = (a.velocities_mps[j], b.velocities_mps[j]);
            let (dx, dy) = (vb[0] - va[0], vb[1] - va[1]);
            m = m.max(dx * dx + dy * dy);
            rel_speed_sq_ahead[j] = m;
        }
        Self {
            a,
            b,
            tol_m: params.contact_tolerance_m,
            rel_speed_sq_ahead,
        }
    }
}

/// The bound over one step: the boxes move at constant velocities and turn rates.
struct Step {
    /// Relative velocity over the step, m/s.
    v_rel_mps: [f64; 2],
    /// The turning term `r_a |w_a| + r_b |w_b|`, m/s.
    turn_mps: f64,
}

impl PairMotion for SampledPair<'_> {
    type Step = Step;
    // The next sample is the step's end: probed as a sample, the last one included.
    const PROBES_STEP_END: bool = false;

    #[inline]
    fn grid(&self) -> &TimeGrid {
        &self.a.grid
    }

    #[inline]
    fn at_sample(&self, j: usize) -> Probe {
        Probe {
            gaps: axis_gaps_obb_obb(&self.a.obb_at_sample(j), &self.b.obb_at_sample(j)),
            // Unused: the velocities are the step's (see `Step`).
            v_rel_mps: [0.0; 2],
        }
    }

    #[inline]
    fn safe_ahead_s(&self, j: usize, probe: &Probe, _limit_s: f64) -> f64 {
        let (a, b) = (self.a, self.b);
        let rate = self.rel_speed_sq_ahead[j].sqrt()
            + a.radius_m * a.turn_ahead_radps[j]
            + b.radius_m * b.turn_ahead_radps[j];
        safe_duration(&probe.gaps, [rate; 4], self.tol_m)
    }

    #[inline]
    fn step(&self, j: usize) -> Step {
        let (a, b) = (self.a, self.b);
        let (va, vb) = (a.velocities_mps[j], b.velocities_mps[j]);
        Step {
            v_rel_mps: [vb[0] - va[0], vb[1] - va[1]],
            turn_mps: a.radius_m * a.turn_radps[j].abs() + b.radius_m * b.turn_radps[j].abs(),
        }
    }

    #[inline]
    fn clock(&self, j: usize) -> StepClock {
        // Time since the step's first sample: the poses within a step are functions of it.
        StepClock {
            origin_s: self.a.grid.time_s(j),
            start: 0.0,
            end: self.a.grid.step_s(),
        }
    }

    #[inline]
    fn safe_step_s(&self, step: &Step, probe: &Probe, _limit_s: f64) -> f64 {
        let mut rates = [0.0; 4];
        for (k, r) in rates.iter_mut().enumerate() {
            *r = probe.gaps.closing_speed(k, step.v_rel_mps) + step.turn_mps;
        }
        safe_duration(&probe.gaps, rates, self.tol_m)
    }

    #[inline]
    fn skip_step_s(&self, _step: &Step, _probe: &Probe, _limit_s: f64) -> Option<f64> {
        None
    }

    #[inline]
    fn probe(&self, j: usize, s: f64) -> Probe {
        let (a, b) = (self.a, self.b);
        Probe {
            gaps: axis_gaps_obb_obb(&a.obb_within_step(j, s), &b.obb_within_step(j, s)),
            v_rel_mps: [0.0; 2],
        }
    }
}

/// How long (s) the gaps certainly stay above `tol_m` when gap k shrinks at most at
/// `rates[k]` m/s: the best axis's `(gap - tol) / rate` (infinite for a gap that cannot
/// shrink), 0 when every gap is at most `tol_m`.
#[inline]
fn safe_duration(gaps: &AxisGaps, rates: [f64; 4], tol_m: f64) -> f64 {
    let mut best = 0.0f64;
    for (gap, rate) in gaps.gaps_m.into_iter().zip(rates) {
        let g = gap - tol_m;
        if g > 0.0 {
            let h = if rate > 0.0 { g / rate } else { f64::INFINITY };
            best = best.max(h);
        }
    }
    best
}

#[cfg(test)]
mod tests;
