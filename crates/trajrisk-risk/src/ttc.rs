//! Continuous time to collision (eq. 17) by conservative advancement and bisection.
//!
//! The first contact time in `[0, t_f]` (s since t0) of two moving boxes. Not the first
//! colliding sample: sampling at 0.1-0.2 s misses pass-throughs and rounds the time up.
//!
//! Certificate: for any fixed unit axis `L`, the gap between the boxes' projections on `L`
//! can shrink over an interval of length `h` by at most
//! `max(0, -σ v_rel · L) h + (A_ego + A_other) h² / 2 + Σ min(r ω h, 2 r)`,
//! where `σ` is the side of `L` the other box is on, `v_rel` the relative velocity at the
//! interval's start, `A` bounds |acceleration|, `ω` the turn rate and `r` the circumradius of
//! each box (a box's projection changes by at most `r` per radian of turn). Boxes moving
//! apart along `L` only lose gap to acceleration and turning. While a gap exceeds that bound (plus
//! the contact tolerance) on one of the four separating-axis candidates, the boxes cannot touch
//! in the interval, and it is skipped. Whole stretches of the horizon are first skipped with
//! the bounds from the current sample to the horizon; within a grid sub-step that cannot be skipped the search advances by
//! the certified safe duration under the sub-step's own (tighter) bounds (conservative
//! advancement: for nearly uniform motion one or two steps land on the contact). Once the
//! safe duration falls below `tolerance_s` the search probes `tolerance_s` ahead, so the
//! reported time is an instant at which the boxes touch, at most `tolerance_s` after the true
//! first contact. The horizon end is an ordinary instant: a contact exactly at t0 + t_f is
//! found. A graze shorter than `tolerance_s` that falls between two probes can be missed.
//!
//! What is skipped without probing uses a second, tighter bound on turning: a box whose
//! projection on `L` is `e` can grow it by at most `r - e` however it turns, so a heading that
//! may jump (slow vehicles, whose heading is held below the hold speed) costs `r - e` per box
//! rather than `2 r`. It only decides which whole stretches (from a sample to a later sample,
//! or the rest of a sub-step) are left unprobed; the probes themselves step by the bound
//! above. A stretch proved apart is one no search finds a contact in, and a search's state at
//! a sample is only that sample, so every result is the one of the search that probes it all.

use crate::candidate::Motion;
use crate::obb::{AxisGaps, axis_gaps_obb_obb};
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

/// Motion bounds that hold over an interval.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    /// Sum of both |acceleration| bounds, m/s².
    accel_mps2: f64,
    /// Turn-rate bound of the ego, rad/s (may be infinite).
    ego_turn_radps: f64,
    /// Turn-rate bound of the other, rad/s (may be infinite).
    other_turn_radps: f64,
}

impl Bounds {
    /// Whether a heading may jump (an infinite turn-rate bound): only then does
    /// [`Search::skip_duration`] prove much more than [`Search::safe_duration`], so only then
    /// is it worth its cost.
    #[inline]
    fn may_jump(&self) -> bool {
        !(self.ego_turn_radps.is_finite() && self.other_turn_radps.is_finite())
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

/// The search from `start_j`; `SKIP`: whether it leaves the stretches that
/// [`Search::skip_duration`] proves apart without probing them (off only to test that this
/// changes no result).
fn search<A: Motion, B: Motion, const SKIP: bool>(
    grid: &TimeGrid,
    ego: &Track<A>,
    other: &Track<B>,
    params: &TtcParams,
    start_j: usize,
) -> (Option<f64>, TtcStats) {
    let mut search = Search::<A, B, SKIP> {
        grid,
        ego,
        other,
        params,
        stats: TtcStats::default(),
    };
    let ttc = search.run(start_j.min(grid.n_steps() - 1));
    (ttc, search.stats)
}

struct Search<'a, A, B, const SKIP: bool> {
    grid: &'a TimeGrid,
    ego: &'a Track<A>,
    other: &'a Track<B>,
    params: &'a TtcParams,
    stats: TtcStats,
}

impl<A: Motion, B: Motion, const SKIP: bool> Search<'_, A, B, SKIP> {
    fn run(&mut self, start_j: usize) -> Option<f64> {
        let grid = self.grid;
        let n = grid.n_steps();
        let tol_m = self.params.contact_tolerance_m;
        let mut j = start_j;
        while j < n {
            self.stats.samples += 1;
            let t = grid.time_s(j);
            let a = self.ego.obb_at_sample(j);
            let b = self.other.obb_at_sample(j);
            let gaps = axis_gaps_obb_obb(&a, &b);
            if gaps.max_gap_m() <= tol_m {
                return Some(t);
            }
            let va = self.ego.samples[j].velocity_mps;
            let vb = self.other.samples[j].velocity_mps;
            let v_rel = [vb[0] - va[0], vb[1] - va[1]];
            // Skip as much of the horizon as the bounds from here to the horizon allow.
            let (se, so) = (&self.ego.samples[j], &self.other.samples[j]);
            let ahead = Bounds {
                accel_mps2: se.accel_bound_ahead_mps2 + so.accel_bound_ahead_mps2,
                ego_turn_radps: se.turn_rate_bound_ahead_radps,
                other_turn_radps: so.turn_rate_bound_ahead_radps,
            };
            // (The longer skip only where allowed: every stretch either proves apart is one
            // that the search leaves without a contact, so where it lands changes nothing.)
            let safe_s = if SKIP && ahead.may_jump() {
                self.skip_duration(&gaps, v_rel, &ahead, grid.horizon_s() - t)
            } else {
                self.safe_duration(&gaps, v_rel, &ahead, grid.horizon_s() - t)
            };
            if t + safe_s >= grid.horizon_s() {
                return None;
            }
            let next = grid.last_index_at_or_before(t + safe_s);
            if next > j {
                j = next;
                continue;
            }
            // Otherwise advance through this sub-step with its own (tighter) bounds.
            let local = Bounds {
                accel_mps2: self.ego.samples[j].accel_bound_mps2
                    + self.other.samples[j].accel_bound_mps2,
                ego_turn_radps: self.ego.samples[j].turn_rate_bound_radps,
                other_turn_radps: self.other.samples[j].turn_rate_bound_radps,
            };
            let t_next = grid.time_s(j + 1);
            if SKIP
                && local.may_jump()
                && t + self.skip_duration(&gaps, v_rel, &local, t_next - t) >= t_next
            {
                j += 1;
                continue;
            }
            if let Some(hit) = self.advance(t, t_next, gaps, v_rel, &local) {
                return Some(hit);
            }
            j += 1;
        }
        None
    }

    /// How long (s) the boxes certainly stay apart from now, by the bound in the module docs
    /// (the rotation terms taken linearly, which only overestimates them); `limit_s` when they
    /// stay apart at least that long (checked first, without square roots).
    fn safe_duration(
        &self,
        gaps: &AxisGaps,
        v_rel: [f64; 2],
        bounds: &Bounds,
        limit_s: f64,
    ) -> f64 {
        let (re, ro) = (self.ego.radius_m, self.other.radius_m);
        let mut slack = -self.params.contact_tolerance_m;
        let mut rate = 0.0;
        for (r, w) in [(re, bounds.ego_turn_radps), (ro, bounds.other_turn_radps)] {
            if w.is_finite() {
                rate += r * w;
            } else {
                slack -= 2.0 * r;
            }
        }
        let acc = bounds.accel_mps2;
        let mut g = [0.0f64; 4];
        let mut b = [0.0f64; 4];
        for k in 0..4 {
            g[k] = gaps.gaps_m[k] + slack;
            b[k] = gaps.closing_speed(k, v_rel) + rate;
            if g[k] > b[k] * limit_s + 0.5 * acc * limit_s * limit_s {
                return limit_s;
            }
        }
        let mut best = 0.0f64;
        for k in 0..4 {
            if g[k] > 0.0 {
                // Largest h with b h + acc h² / 2 <= g, in a form without cancellation.
                let h = 2.0 * g[k] / (b[k] + (b[k] * b[k] + 2.0 * acc * g[k]).sqrt());
                best = best.max(h);
            }
        }
        best
    }

    /// How long (s) the boxes certainly stay apart from now, at least [`Self::safe_duration`]:
    /// a box of circumradius `r` whose projection on an axis is `e` now grows it by at most
    /// `min(r ω h, r - e)` by turning, so a box whose heading may jump (ω infinite) costs
    /// `r - e` on that axis instead of `2 r`, and both boxes may be taken at `r - e` in place
    /// of their linear terms (the better of the two readings counts). Only for skipping: a
    /// stretch it proves contact-free is one that every search leaves without a contact.
    fn skip_duration(
        &self,
        gaps: &AxisGaps,
        v_rel: [f64; 2],
        bounds: &Bounds,
        limit_s: f64,
    ) -> f64 {
        let (re, ro) = (self.ego.radius_m, self.other.radius_m);
        let (le, we) = (self.ego.half_length_m, self.ego.half_width_m);
        let (lo, wo) = (self.other.half_length_m, self.other.half_width_m);
        let ([ca, sa], [cb, sb]) = (gaps.axes[0], gaps.axes[2]);
        let (ac, as_) = ((ca * cb + sa * sb).abs(), (ca * sb - sa * cb).abs());
        // Each box's projection on the four axes (the ego's two, then the other's).
        let ext_e = [le, we, le * ac + we * as_, le * as_ + we * ac];
        let ext_o = [lo * ac + wo * as_, lo * as_ + wo * ac, lo, wo];
        let acc = bounds.accel_mps2;
        let tol = self.params.contact_tolerance_m;
        let solve = |g: f64, b: f64| {
            if g <= 0.0 {
                0.0
            } else if g > b * limit_s + 0.5 * acc * limit_s * limit_s {
                limit_s
            } else {
                2.0 * g / (b + (b * b + 2.0 * acc * g).sqrt())
            }
        };
        let mut best = 0.0f64;
        for k in 0..4 {
            let close = gaps.closing_speed(k, v_rel);
            let g = gaps.gaps_m[k] - tol;
            let (cap_e, cap_o) = ((re - ext_e[k]).max(0.0), (ro - ext_o[k]).max(0.0));
            // Each box linear where its turn rate is bounded, else capped.
            let (mut g1, mut b1) = (g, close);
            for (cap, r, w) in [
                (cap_e, re, bounds.ego_turn_radps),
                (cap_o, ro, bounds.other_turn_radps),
            ] {
                if w.is_finite() {
                    b1 += r * w;
                } else {
                    g1 -= cap;
                }
            }
            let h = solve(g1, b1).max(solve(g - cap_e - cap_o, close));
            if h >= limit_s {
                return limit_s;
            }
            best = best.max(h);
        }
        best
    }

    fn pose(&mut self, t: f64) -> (AxisGaps, [f64; 2]) {
        self.stats.evaluations += 1;
        let (a, va) = self.ego.pose_at(self.grid, t);
        let (b, vb) = self.other.pose_at(self.grid, t);
        (axis_gaps_obb_obb(&a, &b), [vb[0] - va[0], vb[1] - va[1]])
    }

    /// Earliest contact in `(t_a, t_b]` by conservative advancement, given the gaps and
    /// relative velocity at `t_a` (apart) and bounds valid on the interval: jump ahead by the
    /// certified safe duration; once that falls below the tolerance, probe one tolerance ahead.
    fn advance(
        &mut self,
        t_a: f64,
        t_b: f64,
        mut gaps: AxisGaps,
        mut v_rel: [f64; 2],
        bounds: &Bounds,
    ) -> Option<f64> {
        let tol_m = self.params.contact_tolerance_m;
        let tol_s = self.params.tolerance_s;
        let mut t = t_a;
        loop {
            let safe = self.safe_duration(&gaps, v_rel, bounds, t_b - t);
            if t + safe >= t_b {
                return None;
            }
            // Below the tolerance the search probes `tol_s` ahead: a contact found there is
            // within `tol_s` of the first one; a graze shorter than that may be stepped over.
            t = (t + safe.max(tol_s)).min(t_b);
            (gaps, v_rel) = self.pose(t);
            if gaps.max_gap_m() <= tol_m {
                return Some(t);
            }
            // The rest of the sub-step proved apart: no probe in it would touch.
            let skip = SKIP && bounds.may_jump();
            if t >= t_b || skip && t + self.skip_duration(&gaps, v_rel, bounds, t_b - t) >= t_b {
                return None;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::candidate::{EgoCandidate, Quintic};
    use crate::track::OtherMotion;

    fn ego(x: f64, v: f64, a: f64, y: f64, target_y: f64, grid: &TimeGrid) -> Track<EgoCandidate> {
        let lat = Quintic::new(y, 0.0, 0.0, target_y, grid.horizon_s());
        Track::new(EgoCandidate::new(x, v, a, lat), 5.21, 2.04, grid, 0.5)
    }

    fn cv(x: f64, y: f64, vx: f64, vy: f64, grid: &TimeGrid) -> Track<OtherMotion> {
        let m = OtherMotion::ConstantVelocity {
            position_m: [x, y],
            velocity_mps: [vx, vy],
        };
        Track::new(m, 5.21, 2.04, grid, 0.5)
    }

    #[test]
    fn rear_end_ttc_is_gap_over_closing_speed() {
        let grid = TimeGrid::new(0.1, 5.0);
        let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
        let o = cv(40.0, 2.0, 20.0, 0.0, &grid);
        let (ttc, stats) = time_to_collision_with_stats(&grid, &e, &o, &TtcParams::default());
        let ttc = ttc.unwrap();
        assert!((ttc - 3.479).abs() <= 1e-3, "ttc = {ttc}");
        assert!(
            ttc >= 3.479 - 1e-9,
            "reported time must be a touching instant"
        );
        assert!(stats.samples < 10, "{stats:?}");
    }

    /// A search started at any sample up to the sub-step of the first contact (as the risk
    /// kernel starts it, after its margins proved the earlier sub-steps apart) reports the
    /// contact of a search from t0, bit for bit; one that never touches stays `None`.
    #[test]
    fn a_search_started_before_the_contact_finds_the_same_instant() {
        let grid = TimeGrid::new(0.1, 5.0);
        let pairs = [
            (
                ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid),
                cv(40.0, 2.0, 20.0, 0.0, &grid),
            ),
            (
                ego(0.0, 30.0, 0.0, 2.0, 6.0, &grid),
                cv(15.0, 6.0, 28.0, 0.0, &grid),
            ),
            (
                ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid),
                cv(-30.0, 2.0, 40.0, 0.0, &grid),
            ),
            (
                ego(0.0, 30.0, -3.0, 2.0, 2.0, &grid),
                cv(40.0, 2.0, 20.0, 0.0, &grid),
            ),
        ];
        let params = TtcParams::default();
        let mut contacts = 0;
        for (e, o) in &pairs {
            let from_t0 = time_to_collision(&grid, e, o, &params);
            let last = from_t0.map_or(grid.n_steps() - 1, |t| grid.step_index(t));
            for start in 0..=last {
                let (ttc, _) = time_to_collision_from(&grid, e, o, &params, start);
                assert_eq!(
                    ttc.map(f64::to_bits),
                    from_t0.map(f64::to_bits),
                    "start {start}: {ttc:?} vs {from_t0:?}"
                );
            }
            contacts += usize::from(from_t0.is_some());
        }
        assert_eq!(contacts, 3);
    }

    #[test]
    fn overlap_at_t0_gives_zero() {
        let grid = TimeGrid::new(0.1, 5.0);
        let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
        let o = cv(3.0, 2.5, 30.0, 0.0, &grid);
        assert_eq!(
            time_to_collision(&grid, &e, &o, &TtcParams::default()),
            Some(0.0)
        );
    }

    #[test]
    fn contact_exactly_at_the_horizon_is_found() {
        let grid = TimeGrid::new(0.1, 5.0);
        let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
        // Bumpers meet exactly at t = 5 s: gap 50 m closed at 10 m/s.
        let o = cv(55.21, 2.0, 20.0, 0.0, &grid);
        let ttc = time_to_collision(&grid, &e, &o, &TtcParams::default()).unwrap();
        assert!((ttc - 5.0).abs() <= 1e-3, "ttc = {ttc}");
        // A hair farther: no contact.
        let o = cv(55.22, 2.0, 20.0, 0.0, &grid);
        assert_eq!(
            time_to_collision(&grid, &e, &o, &TtcParams::default()),
            None
        );
    }

    #[test]
    fn pass_through_between_samples_is_found() {
        // A fast crossing vehicle that overlaps the ego only for a few ms, between two 0.1 s
        // samples: a sampled check would miss it.
        let grid = TimeGrid::new(0.1, 5.0);
        let e = ego(0.0, 0.0, 0.0, 0.0, 0.0, &grid);
        // Crossing at 100 m/s along y, at x = 0, centre at y = 0 at t = 1.05 s.
        let o = cv(0.0, -105.0, 0.0, 100.0, &grid);
        let ttc = time_to_collision(&grid, &e, &o, &TtcParams::default()).unwrap();
        // Its box (5.21 long along y) touches the ego (2.04 wide) when the centres are
        // (5.21 + 2.04) / 2 apart in y.
        let expected = 1.05 - (5.21 + 2.04) / 2.0 / 100.0;
        assert!(
            (ttc - expected).abs() <= 1e-3,
            "ttc = {ttc}, expected {expected}"
        );
        for j in 0..grid.len() {
            let sep = crate::obb::separation_obb_obb(&e.obb_at_sample(j), &o.obb_at_sample(j));
            assert!(sep > 0.0, "sample {j} should miss the contact");
        }
    }

    #[test]
    fn parallel_adjacent_lanes_never_collide() {
        let grid = TimeGrid::new(0.1, 5.0);
        let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
        let o = cv(-20.0, 6.0, 40.0, 0.0, &grid);
        let (ttc, stats) = time_to_collision_with_stats(&grid, &e, &o, &TtcParams::default());
        assert_eq!(ttc, None);
        assert!(stats.samples <= 2, "{stats:?}");
    }

    #[test]
    fn lane_change_into_a_car_is_found_and_matches_dense_sampling() {
        let grid = TimeGrid::new(0.1, 5.0);
        let e = ego(0.0, 30.0, 0.0, 2.0, 6.0, &grid);
        let o = cv(15.0, 6.0, 28.0, 0.0, &grid);
        let ttc = time_to_collision(&grid, &e, &o, &TtcParams::default()).unwrap();
        // Dense reference at 0.1 ms.
        let mut reference = None;
        for k in 0..=50_000 {
            let t = k as f64 * 1e-4;
            let (a, _) = e.pose_at(&grid, t);
            let (b, _) = o.pose_at(&grid, t);
            if crate::obb::intersects_obb_obb(&a, &b) {
                reference = Some(t);
                break;
            }
        }
        let reference = reference.unwrap();
        assert!(
            (ttc - reference).abs() <= 1.1e-3,
            "ttc {ttc} vs {reference}"
        );
    }

    /// Skipping what the extent bound proves apart changes no result: on random encounters in
    /// slow traffic (speeds around the hold speed, where headings may jump and the plain
    /// search probes every `tolerance_s`), braking egos and lane changes, the search reports
    /// bit for bit what the search without the skips does, with far fewer evaluations.
    #[test]
    fn skipping_proved_stretches_changes_no_result() {
        let grid = TimeGrid::new(0.1, 5.0);
        let params = TtcParams::default();
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = |lo: f64, hi: f64| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
        };
        let (mut hits, mut evals_plain, mut evals_skip) = (0, 0, 0);
        for _ in 0..400 {
            let v0 = uniform(0.0, 3.0);
            let e = ego(0.0, v0, uniform(-5.0, 2.0), uniform(1.0, 3.0), 2.0, &grid);
            // A slow vehicle through jittered positions: its speed crosses the hold speed.
            let (x0, y0) = (uniform(-12.0, 15.0), uniform(0.0, 7.0));
            let v = uniform(0.0, 1.5);
            let knots: Vec<[f64; 2]> = (0..=25)
                .map(|k| {
                    let t = 0.2 * k as f64;
                    [x0 + v * t + uniform(-0.15, 0.15), y0 + uniform(-0.05, 0.05)]
                })
                .collect();
            let spline = crate::spline::CubicSpline2::new(0.2, &knots, [v, 0.0]).unwrap();
            let o = Track::new(OtherMotion::Spline(spline), 4.5, 1.9, &grid, 0.5);
            let (plain, sp) = search::<_, _, false>(&grid, &e, &o, &params, 0);
            let (skip, ss) = search::<_, _, true>(&grid, &e, &o, &params, 0);
            assert_eq!(skip.map(f64::to_bits), plain.map(f64::to_bits));
            hits += usize::from(plain.is_some());
            (evals_plain, evals_skip) = (evals_plain + sp.evaluations, evals_skip + ss.evaluations);
        }
        assert!((40..360).contains(&hits), "{hits} contacts");
        assert!(
            evals_skip * 2 < evals_plain,
            "{evals_skip} vs {evals_plain}"
        );
    }
}
