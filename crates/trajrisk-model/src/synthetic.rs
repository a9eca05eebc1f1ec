//! Synthetic samples in the cache's layout: for benchmarks and tests, never for results.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{OV_RAW_FEATURES, SV_RAW_FEATURES, SV_SLOTS};
use crate::inputs::SampleArrays;

/// Owned sample arrays (see [`SampleArrays`] for the layout).
#[derive(Debug, Clone)]
pub struct OwnedSamples {
    /// Number of samples.
    pub n: usize,
    /// History steps.
    pub history_steps: usize,
    /// Future steps.
    pub future_steps: usize,
    /// `[n, T, 6]`.
    pub ov_hist: Vec<f32>,
    /// `[n, 11, T, 12]`.
    pub sv_hist: Vec<f32>,
    /// `[n, 11]`.
    pub sv_mask: Vec<f32>,
    /// `[n, 11, T]`.
    pub sv_hist_valid: Vec<f32>,
    /// `[n, F, 2]`.
    pub fut: Vec<f32>,
}

impl OwnedSamples {
    /// Borrowed view.
    pub fn arrays(&self) -> SampleArrays<'_> {
        SampleArrays {
            n: self.n,
            history_steps: self.history_steps,
            future_steps: self.future_steps,
            ov_hist: &self.ov_hist,
            sv_hist: &self.sv_hist,
            sv_mask: &self.sv_mask,
            sv_hist_valid: &self.sv_hist_valid,
            fut: Some(&self.fut),
        }
    }

    /// Highway-like random samples: the OV drives at 20-35 m/s with a small random
    /// acceleration and lateral drift, SVs sit at their slots' offsets with their own speeds;
    /// about a quarter of the slots are empty. Step `dt` = 0.2 s.
    #[allow(clippy::needless_range_loop)]
    pub fn highway(n: usize, history_steps: usize, future_steps: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dt = 0.2f32;
        let (t, f) = (history_steps, future_steps);
        let mut s = Self {
            n,
            history_steps,
            future_steps,
            ov_hist: vec![0.0; n * t * OV_RAW_FEATURES],
            sv_hist: vec![0.0; n * SV_SLOTS * t * SV_RAW_FEATURES],
            sv_mask: vec![0.0; n * SV_SLOTS],
            sv_hist_valid: vec![0.0; n * SV_SLOTS * t],
            fut: vec![0.0; n * f * 2],
        };
        // Longitudinal and lateral offsets of each slot (ef, eff, eb, lf, lff, la, lb, rf, rff, ra, rb).
        let slot_dx = [
            25.0, 50.0, -25.0, 25.0, 50.0, 0.0, -25.0, 25.0, 50.0, 0.0, -25.0,
        ];
        let slot_dy = [
            0.0, 0.0, 0.0, 3.75, 3.75, 3.75, 3.75, -3.75, -3.75, -3.75, -3.75,
        ];
        for i in 0..n {
            let v = rng.random_range(20.0..35.0f32);
            let a = rng.random_range(-0.5..0.5f32);
            let vy = rng.random_range(-0.3..0.3f32);
            let state = |tau: f32| {
                [
                    v * tau + 0.5 * a * tau * tau,
                    vy * tau,
                    v + a * tau,
                    vy,
                    a,
                    0.0,
                ]
            };
            let mut ov_states = vec![[0.0f32; 6]; t];
            for (step, st) in ov_states.iter_mut().enumerate() {
                let tau = (step as f32 - (t - 1) as f32) * dt;
                *st = state(tau);
                s.ov_hist[(i * t + step) * 6..][..6].copy_from_slice(st);
            }
            for k in 0..f {
                let tau = (k + 1) as f32 * dt;
                let st = state(tau);
                s.fut[(i * f + k) * 2] = st[0];
                s.fut[(i * f + k) * 2 + 1] = st[1];
            }
            for slot in 0..SV_SLOTS {
                if rng.random_range(0.0..1.0f32) < 0.25 {
                    continue;
                }
                s.sv_mask[i * SV_SLOTS + slot] = 1.0;
                let sv_v = v + rng.random_range(-3.0..3.0f32);
                let x0 = slot_dx[slot] + rng.random_range(-8.0..8.0f32);
                let y0 = slot_dy[slot] + rng.random_range(-0.5..0.5f32);
                let first_seen = if rng.random_range(0.0..1.0f32) < 0.2 {
                    rng.random_range(0..t)
                } else {
                    0
                };
                for step in first_seen..t {
                    let tau = (step as f32 - (t - 1) as f32) * dt;
                    let sv = [x0 + sv_v * tau, y0, sv_v, 0.0, 0.0, 0.0];
                    let ov = ov_states[step];
                    let at = ((i * SV_SLOTS + slot) * t + step) * SV_RAW_FEATURES;
                    for q in 0..6 {
                        s.sv_hist[at + q] = sv[q];
                        s.sv_hist[at + 6 + q] = sv[q] - ov[q];
                    }
                    s.sv_hist_valid[(i * SV_SLOTS + slot) * t + step] = 1.0;
                }
            }
        }
        s
    }
}
