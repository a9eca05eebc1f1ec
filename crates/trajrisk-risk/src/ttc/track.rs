//! The bounds of two [`Track`]s on the risk time grid, for the search of the parent module.
//!
//! Certificate: for any fixed unit axis `L`, the gap between the boxes' projections on `L`
//! can shrink over an interval of length `h` by at most
//! `max(0, -σ v_rel · L) h + (A_ego + A_other) h² / 2 + Σ min(r ω h, 2 r)`,
//! where `σ` is the side of `L` the other box is on, `v_rel` the relative velocity at the
//! interval's start, `A` bounds |acceleration|, `ω` the turn rate and `r` the circumradius of
//! each box (a box's projection changes by at most `r` per radian of turn). Boxes moving
//! apart along `L` only lose gap to acceleration and turning. The bounds from a sample to the
//! horizon are the tracks' `*_ahead` ones, those of a sub-step its own.
//!
//! What is skipped without probing uses a second, tighter bound on turning: a box whose
//! projection on `L` is `e` can grow it by at most `r - e` however it turns, so a heading that
//! may jump (slow vehicles, whose heading is held below the hold speed) costs `r - e` per box
//! rather than `2 r`. It only decides which whole stretches (from a sample to a later sample,
//! or the rest of a sub-step) are left unprobed; the probes themselves step by the bound
//! above.

use super::{PairMotion, Probe, StepClock, TtcParams};
use crate::candidate::Motion;
use crate::obb::{AxisGaps, axis_gaps_obb_obb};
use crate::track::{TimeGrid, Track};

/// Motion bounds that hold over an interval.
#[derive(Debug, Clone, Copy)]
pub(super) struct Bounds {
    /// Sum of both |acceleration| bounds, m/s².
    accel_mps2: f64,
    /// Turn-rate bound of the ego, rad/s (may be infinite).
    ego_turn_radps: f64,
    /// Turn-rate bound of the other, rad/s (may be infinite).
    other_turn_radps: f64,
}

impl Bounds {
    /// Whether a heading may jump (an infinite turn-rate bound): only then does
    /// [`TrackPair::skip_duration`] prove much more than [`TrackPair::safe_duration`], so
    /// only then is it worth its cost.
    #[inline]
    fn may_jump(&self) -> bool {
        !(self.ego_turn_radps.is_finite() && self.other_turn_radps.is_finite())
    }
}

/// Two tracks on one grid; `SKIP`: whether the turning bound's skips are taken.
pub(super) struct TrackPair<'a, A, B, const SKIP: bool> {
    pub(super) grid: &'a TimeGrid,
    pub(super) ego: &'a Track<A>,
    pub(super) other: &'a Track<B>,
    pub(super) params: &'a TtcParams,
}

impl<A: Motion, B: Motion, const SKIP: bool> PairMotion for TrackPair<'_, A, B, SKIP> {
    type Step = Bounds;
    // The poses within a sub-step are the motions' own, also at its end (the horizon's
    // included), not the samples'.
    const PROBES_STEP_END: bool = true;

    #[inline]
    fn grid(&self) -> &TimeGrid {
        self.grid
    }

    #[inline]
    fn at_sample(&self, j: usize) -> Probe {
        let gaps = axis_gaps_obb_obb(&self.ego.obb_at_sample(j), &self.other.obb_at_sample(j));
        let va = self.ego.samples[j].velocity_mps;
        let vb = self.other.samples[j].velocity_mps;
        Probe {
            gaps,
            v_rel_mps: [vb[0] - va[0], vb[1] - va[1]],
        }
    }

    #[inline]
    fn safe_ahead_s(&self, j: usize, probe: &Probe, limit_s: f64) -> f64 {
        let (se, so) = (&self.ego.samples[j], &self.other.samples[j]);
        let ahead = Bounds {
            accel_mps2: se.accel_bound_ahead_mps2 + so.accel_bound_ahead_mps2,
            ego_turn_radps: se.turn_rate_bound_ahead_radps,
            other_turn_radps: so.turn_rate_bound_ahead_radps,
        };
        // (The longer skip only where allowed: every stretch either proves apart is one
        // that the search leaves without a contact, so where it lands changes nothing.)
        if SKIP && ahead.may_jump() {
            self.skip_duration(&probe.gaps, probe.v_rel_mps, &ahead, limit_s)
        } else {
            self.safe_duration(&probe.gaps, probe.v_rel_mps, &ahead, limit_s)
        }
    }

    #[inline]
    fn step(&self, j: usize) -> Bounds {
        let (se, so) = (&self.ego.samples[j], &self.other.samples[j]);
        Bounds {
            accel_mps2: se.accel_bound_mps2 + so.accel_bound_mps2,
            ego_turn_radps: se.turn_rate_bound_radps,
            other_turn_radps: so.turn_rate_bound_radps,
        }
    }

    #[inline]
    fn clock(&self, j: usize) -> StepClock {
        // Absolute time: the motions are functions of the time since t0.
        StepClock {
            origin_s: 0.0,
            start: self.grid.time_s(j),
            end: self.grid.time_s(j + 1),
        }
    }

    #[inline]
    fn safe_step_s(&self, step: &Bounds, probe: &Probe, limit_s: f64) -> f64 {
        self.safe_duration(&probe.gaps, probe.v_rel_mps, step, limit_s)
    }

    #[inline]
    fn skip_step_s(&self, step: &Bounds, probe: &Probe, limit_s: f64) -> Option<f64> {
        (SKIP && step.may_jump())
            .then(|| self.skip_duration(&probe.gaps, probe.v_rel_mps, step, limit_s))
    }

    #[inline]
    fn probe(&self, _j: usize, t_s: f64) -> Probe {
        let (a, va) = self.ego.pose_at(self.grid, t_s);
        let (b, vb) = self.other.pose_at(self.grid, t_s);
        Probe {
            gaps: axis_gaps_obb_obb(&a, &b),
            v_rel_mps: [vb[0] - va[0], vb[1] - va[1]],
        }
    }
}

impl<A, B, const SKIP: bool> TrackPair<'_, A, B, SKIP> {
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
}
