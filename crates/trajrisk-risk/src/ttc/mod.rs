//! Continuous time to collision (eq. 17) by conservative advancement and bisection.
//!
//! The first contact time in `[0, t_f]` (s since t0) of two moving boxes. Not the first
//! colliding sample: sampling at 0.1-0.2 s misses pass-throughs and rounds the time up.
//!
//! One search serves every motion ([`PairMotion`]): the motion gives the pair's poses at its
//! samples and within a sub-step, and a bound on how far the gap between the boxes'
//! projections on the four separating-axis candidates can shrink, over the rest of the
//! horizon and within one sub-step; the search does the bracketing. While a gap exceeds that
//! bound (plus the contact tolerance) on one axis, the boxes cannot touch in the interval,
//! and it is skipped. Whole stretches of the horizon are first skipped with the bound from
//! the current sample to the horizon, landing on a sample; within a grid sub-step that cannot
//! be skipped the search advances by the certified safe duration under the sub-step's own
//! (tighter) bound (conservative advancement: for nearly uniform motion one or two steps land
//! on the contact). Once the safe duration falls below `tolerance_s` the search probes
//! `tolerance_s` ahead, so the reported time is an instant at which the boxes touch, at most
//! `tolerance_s` after the true first contact. The horizon end is an ordinary instant: a
//! contact exactly at t0 + t_f is found. A graze shorter than `tolerance_s` that falls
//! between two probes can be missed. A motion may give a second bound that only decides what
//! is left unprobed (the rest of a sub-step); the probes step by the first.
//!
//! A stretch proved apart is one no search finds a contact in, and a search's state at a
//! sample is only that sample, so every result is the one of the search that probes it all:
//! where the jumps land, where the search starts (before the first contact) and what the
//! skip-only bound leaves out change the work, never the result.
//!
//! The motions: [`Track`]s on the risk time grid (candidates, splines; bounds in `track.rs`)
//! and the piecewise-linear trajectories of [`crate::sampled`].

mod track;

use crate::candidate::Motion;
use crate::obb::AxisGaps;
use crate::track::{TimeGrid, Track};

/// Parameters of [`time_to_collision`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TtcParams {
    /// Time resolution of the search: the reported contact is at most this late, s.
    pub tolerance_s: f64,
    /// Boxes closer than this (by the separating-axis gap) count as touching, m.
    pub contact_tolerance_m: f64,
}

impl Default for TtcParams {
    fn default() -> Self {
        Self {
            tolerance_s: 1e-3,
            contact_tolerance_m: 1e-6,
        }
    }
}

/// Statistics of one TTC search (for tests and tuning).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TtcStats {
    /// Grid samples visited.
    pub samples: usize,
    /// Continuous-time pose evaluations (within sub-steps).
    pub evaluations: usize,
}

/// First contact time of `ego` and `other` in `[0, horizon]`, s since t0; `None` when they do
/// not touch within the horizon (eq. 17 then gives t_f). `Some(0.0)` when they overlap at t0.
pub fn time_to_collision<A: Motion, B: Motion>(
    grid: &TimeGrid,
    ego: &Track<A>,
    other: &Track<B>,
    params: &TtcParams,
) -> Option<f64> {
    time_to_collision_with_stats(grid, ego, other, params).0
}

/// [`time_to_collision`] and the work it took.
pub fn time_to_collision_with_stats<A: Motion, B: Motion>(
    grid: &TimeGrid,
    ego: &Track<A>,
    other: &Track<B>,
    params: &TtcParams,
) -> (Option<f64>, TtcStats) {
    time_to_collision_from(grid, ego, other, params, 0)
}

/// [`time_to_collision_with_stats`] for a pair known not to touch before grid sample
/// `start_j` (every sub-step before it proved apart, e.g. by the risk kernel's margins): the
/// search starts at that sample. The result is the one of a search from t0: a search only
/// leaves a sub-step that it proves contact-free, and jumps land on samples, so both reach the
/// sub-step of the first contact at its first sample and proceed from there alike.
pub fn time_to_collision_from<A: Motion, B: Motion>(
    grid: &TimeGrid,
    ego: &Track<A>,
    other: &Track<B>,
    params: &TtcParams,
    start_j: usize,
) -> (Option<f64>, TtcStats) {
    search::<A, B, true>(grid, ego, other, params, start_j)
}

/// The search of two tracks from `start_j`; `SKIP`: whether it leaves the stretches that the
/// turning bound of `track.rs` proves apart without probing them (off only to test that this
/// changes no result).
fn search<A: Motion, B: Motion, const SKIP: bool>(
    grid: &TimeGrid,
    ego: &Track<A>,
    other: &Track<B>,
    params: &TtcParams,
    start_j: usize,
) -> (Option<f64>, TtcStats) {
    let pair = track::TrackPair::<A, B, SKIP> {
        grid,
        ego,
        other,
        params,
    };
    first_contact(&pair, params, start_j)
}

/// The separating-axis gaps of a pair at one instant and the relative velocity (other minus
/// ego, m/s) its bound reads the closing speeds from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Probe {
    /// The gaps on the four separating-axis candidates.
    pub(crate) gaps: AxisGaps,
    /// Relative velocity, m/s.
    pub(crate) v_rel_mps: [f64; 2],
}

/// The clock the search advances through sub-step `j` with: from `start` to `end`, the
/// instant being `origin_s + u` (s since t0). A motion whose poses within a sub-step are
/// functions of the time since its first sample counts from 0 there, one of absolute time
/// from 0 at t0: each then accumulates its probes in the arithmetic its poses use.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepClock {
    /// What `u` counts from, s since t0.
    pub(crate) origin_s: f64,
    /// `u` at the sub-step's first sample.
    pub(crate) start: f64,
    /// `u` at its end (the next sample).
    pub(crate) end: f64,
}

/// A pair of moving boxes as the TTC search sees it: samples at the times of a grid, poses
/// at the samples and within each sub-step, and bounds on how long the boxes certainly stay
/// apart.
pub(crate) trait PairMotion {
    /// The bound valid over one sub-step, prepared once per sub-step.
    type Step;
    /// Whether the advancement through a sub-step probes its end itself (with the pose within
    /// the sub-step); otherwise the next sample's check does, the horizon's included.
    const PROBES_STEP_END: bool;

    /// The sample times.
    fn grid(&self) -> &TimeGrid;
    /// The pair at sample `j`.
    fn at_sample(&self, j: usize) -> Probe;
    /// How long (s) the boxes certainly stay apart after sample `j` (in the state `probe`),
    /// by bounds valid up to the horizon; `limit_s` is the time left to it.
    fn safe_ahead_s(&self, j: usize, probe: &Probe, limit_s: f64) -> f64;
    /// The bound over sub-step `j`.
    fn step(&self, j: usize) -> Self::Step;
    /// The clock of sub-step `j`.
    fn clock(&self, j: usize) -> StepClock;
    /// How long (s) the boxes certainly stay apart from `probe`, within the sub-step whose
    /// bound is `step`; `limit_s` is what is left of the sub-step.
    fn safe_step_s(&self, step: &Self::Step, probe: &Probe, limit_s: f64) -> f64;
    /// A longer proof than [`Self::safe_step_s`] that only decides whether the rest of the
    /// sub-step is left unprobed; `None` where the motion has none worth its cost.
    fn skip_step_s(&self, step: &Self::Step, probe: &Probe, limit_s: f64) -> Option<f64>;
    /// The pair at `u` on the clock of sub-step `j`.
    fn probe(&self, j: usize, u: f64) -> Probe;
}

/// First contact of `pair` from sample `start_j` (see the module docs) and the work it took.
#[inline]
pub(crate) fn first_contact<P: PairMotion>(
    pair: &P,
    params: &TtcParams,
    start_j: usize,
) -> (Option<f64>, TtcStats) {
    let mut stats = TtcStats::default();
    let ttc = run(pair, params, start_j, &mut stats);
    (ttc, stats)
}

#[inline]
fn run<P: PairMotion>(
    pair: &P,
    params: &TtcParams,
    start_j: usize,
    stats: &mut TtcStats,
) -> Option<f64> {
    let grid = pair.grid();
    let n = grid.n_steps();
    let horizon_s = grid.horizon_s();
    let tol_m = params.contact_tolerance_m;
    let mut j = start_j.min(n - 1);
    while j < n {
        stats.samples += 1;
        let t = grid.time_s(j);
        let probe = pair.at_sample(j);
        if probe.gaps.max_gap_m() <= tol_m {
            return Some(t);
        }
        // Skip as much of the horizon as the bounds from here to the horizon allow.
        let safe_s = pair.safe_ahead_s(j, &probe, horizon_s - t);
        if t + safe_s > horizon_s {
            return None;
        }
        let next = grid.last_index_at_or_before(t + safe_s);
        if next > j {
            j = next;
            continue;
        }
        // Otherwise advance through this sub-step with its own (tighter) bound.
        if let Some(hit) = advance(pair, params, j, probe, stats) {
            return Some(hit);
        }
        j += 1;
    }
    if P::PROBES_STEP_END {
        return None;
    }
    let gaps = pair.at_sample(n).gaps;
    (gaps.max_gap_m() <= tol_m).then_some(horizon_s)
}

/// Earliest contact in sub-step `j` after its first sample (where the pair is apart, in the
/// state `probe`) by conservative advancement: jump ahead by the certified safe duration;
/// once that falls below the tolerance, probe one tolerance ahead.
#[inline]
fn advance<P: PairMotion>(
    pair: &P,
    params: &TtcParams,
    j: usize,
    mut probe: Probe,
    stats: &mut TtcStats,
) -> Option<f64> {
    let tol_m = params.contact_tolerance_m;
    let tol_s = params.tolerance_s;
    let step = pair.step(j);
    let StepClock {
        origin_s,
        start,
        end,
    } = pair.clock(j);
    let mut u = start;
    loop {
        // The rest of the sub-step proved apart: no probe in it would touch.
        if let Some(skip) = pair.skip_step_s(&step, &probe, end - u)
            && u + skip >= end
        {
            return None;
        }
        let safe = pair.safe_step_s(&step, &probe, end - u);
        if u + safe >= end {
            return None;
        }
        // Below the tolerance the search probes `tol_s` ahead: a contact found there is
        // within `tol_s` of the first one; a graze shorter than that may be stepped over.
        u += safe.max(tol_s);
        if u >= end {
            if !P::PROBES_STEP_END {
                return None;
            }
            u = end;
        }
        stats.evaluations += 1;
        probe = pair.probe(j, u);
        if probe.gaps.max_gap_m() <= tol_m {
            return Some(origin_s + u);
        }
        if u >= end {
            return None;
        }
    }
}

#[cfg(test)]
mod tests;
