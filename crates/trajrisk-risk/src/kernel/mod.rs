//! The per-pair kernel of the risk engine: the other vehicles prepared once per scene, the
//! ego's lateral profiles sampled once per target, and, per candidate and vehicle, the TTC
//! search, the temporal term, one vectorised f32 loop over the samples (margins on the ego's
//! axes, spatial term, union `keep *= 1 - risk_i`) and the minimum distance.
//!
//! `prepare`: the inputs, once per scene; `pass`: the vectorised loops; `distance`: the
//! minimum distance; here the per-candidate evaluation that runs them.

mod distance;
mod pass;
mod prepare;

use distance::min_distance;
pub(crate) use pass::{
    DrawSink, PairPass, accumulate_draw, min_of, pair_pass, pair_pass_contact, pair_pass_draw,
    pair_pass_draw_into, redo_draw, rescale_pair, temporal_terms,
};
pub(crate) use prepare::{
    EgoSlot, PreparedOthers, candidate_grid, ego_envelope, ego_track, relevant_vehicles,
};

use crate::VehicleRisk;
use crate::candidate::EgoCandidate;
use crate::config::{NoContactTtc, RiskConfig};
use crate::risk::RiskWeights;
use crate::track::{OtherMotion, TimeGrid, Track};
use crate::ttc::{TtcParams, time_to_collision_from};

pub(crate) struct Context<'a> {
    pub(crate) grid: TimeGrid,
    pub(crate) times_s: Vec<f64>,
    pub(crate) weights: RiskWeights,
    pub(crate) ttc: TtcParams,
    others: &'a PreparedOthers,
    /// Per sample, the step to the next one (0 at the last and in the padding), s.
    pub(crate) step_s: Vec<f32>,
    /// Length of the per-sample buffers of the risk loop: the samples padded to whole
    /// chunks of eight.
    pub(crate) padded_len: usize,
    /// Indices into `others` of the vehicles in the union (the relevance filter).
    pub(crate) relevant: Vec<usize>,
    /// The temporal term over the grid for a vehicle that does not collide: zero, or with
    /// `no_contact_ttc = "horizon"` eq. 20 at TTC = t_f; most pairs share it.
    pub(crate) temporal_no_contact: Vec<f32>,
}

/// Per-thread buffers of [`Context::evaluate`], one value per grid sample. The per-sample
/// risk arithmetic runs in f32 (eight lanes per AVX register): risks are in [0, 1] and need
/// 1e-6, not 1e-16 (the `oracle` integration tests check 1e-6 against an f64 evaluation with
/// libm on random scenes).
#[derive(Default)]
pub(crate) struct Scratch {
    keep: Vec<f32>,
    keep_out: Vec<f32>,
    temporal: Vec<f32>,
    spatial: Vec<f32>,
    lb_sq_m2: Vec<f32>,
    candidates: Vec<usize>,
}

impl<'a> Context<'a> {
    pub(crate) fn new(
        grid: TimeGrid,
        config: &RiskConfig,
        others: &'a PreparedOthers,
        relevant: Vec<usize>,
    ) -> Self {
        let weights = RiskWeights::new(config);
        let times_s = grid.times_s();
        let mut temporal_no_contact = Vec::new();
        match config.no_contact_ttc {
            NoContactTtc::Horizon => temporal_terms(
                &weights,
                grid.horizon_s(),
                &times_s,
                times_s.len(),
                &mut temporal_no_contact,
            ),
            NoContactTtc::None => temporal_no_contact.resize(times_s.len(), 0.0),
        }
        let padded_len = times_s.len().div_ceil(8) * 8;
        temporal_no_contact.resize(padded_len, 0.0);
        let step_s = (0..padded_len)
            .map(|j| match (times_s.get(j), times_s.get(j + 1)) {
                (Some(t), Some(next)) => (next - t) as f32,
                _ => 0.0,
            })
            .collect();
        Self {
            grid,
            times_s,
            step_s,
            padded_len,
            weights,
            ttc: TtcParams {
                tolerance_s: config.ttc_tolerance_s,
                contact_tolerance_m: config.contact_tolerance_m,
            },
            others,
            relevant,
            temporal_no_contact,
        }
    }

    /// The first contact of a pair after its pass: the TTC search from the first sub-step the
    /// margins cannot prove apart, none when they prove the whole horizon.
    #[inline]
    pub(crate) fn first_contact(
        &self,
        ego: &Track<EgoCandidate>,
        other: &Track<OtherMotion>,
        pass: PairPass,
    ) -> Option<f64> {
        pass.first_touch
            .and_then(|j| time_to_collision_from(&self.grid, ego, other, &self.ttc, j).0)
    }

    /// What one pair's pass (with the margin norms, `lb_sq_m2`) and first contact `hit` say
    /// of the vehicle `(other, id)`: its TTC, contact and minimum distance to the candidate.
    pub(crate) fn vehicle_risk(
        &self,
        ego: &Track<EgoCandidate>,
        (other, id): (&Track<OtherMotion>, u64),
        hit: Option<f64>,
        pass: PairPass,
        lb_sq_m2: &[f32],
        candidates: &mut Vec<usize>,
    ) -> VehicleRisk {
        let min_distance_m = if hit.is_some() {
            0.0
        } else {
            min_distance(
                ego,
                other,
                lb_sq_m2,
                self.grid.len(),
                (pass.min_lb_sq_m2, pass.min_lb_at),
                candidates,
            )
        };
        VehicleRisk {
            id,
            ttc_s: hit.unwrap_or(self.grid.horizon_s()),
            collides: hit.is_some(),
            min_distance_m,
        }
    }

    /// Union risk over the time grid (into `row`, one value per sample) and the per-vehicle
    /// summaries (the vehicles in the union, in scene order) of one candidate.
    pub(crate) fn evaluate(
        &self,
        ego: &Track<EgoCandidate>,
        scratch: &mut Scratch,
        row: &mut [f64],
    ) -> Vec<VehicleRisk> {
        let grid = &self.grid;
        let n = grid.len();
        let w = &self.weights;
        let Scratch {
            keep,
            keep_out,
            temporal,
            spatial,
            lb_sq_m2,
            candidates,
        } = scratch;
        // Π (1 - risk_i(t_j)), accumulated vehicle by vehicle.
        let len = self.padded_len;
        keep.clear();
        keep.resize(len, 1.0);
        for v in [&mut *keep_out, &mut *spatial, &mut *lb_sq_m2] {
            v.resize(len, 0.0);
        }
        let tol_m = self.ttc.contact_tolerance_m as f32;
        let mut vehicles = Vec::with_capacity(self.relevant.len());
        for &i in &self.relevant {
            let (other, id) = (&self.others.tracks[i], self.others.ids[i]);
            let pass = pair_pass(
                w,
                ego,
                other,
                &self.step_s,
                tol_m,
                &self.temporal_no_contact,
                keep,
                keep_out,
                spatial,
                lb_sq_m2,
            );
            // The TTC search runs only where the margins cannot prove the boxes apart, from
            // the first sub-step they cannot.
            let hit = self.first_contact(ego, other, pass);
            if let Some(t) = hit {
                temporal_terms(w, t, &self.times_s, len, temporal);
                rescale_pair(temporal, spatial, keep, keep_out);
            }
            std::mem::swap(keep, keep_out);
            vehicles.push(self.vehicle_risk(ego, (other, id), hit, pass, lb_sq_m2, candidates));
        }
        for (r, &k) in row.iter_mut().zip(&keep[..n]) {
            *r = 1.0 - f64::from(k);
        }
        vehicles
    }
}
