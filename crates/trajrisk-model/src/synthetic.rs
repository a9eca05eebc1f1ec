//! Synthetic samples in the cache's layout: for benchmarks and tests, never for results. The
//! layout is the data crate's own [`SampleBuffers`] (the one definition the cache writes and
//! reads), with the step that makes it a time protocol.

use std::ops::{Deref, DerefMut};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajrisk_core::TimeProtocol;
use trajrisk_data::samples::SampleBuffers;

use crate::config::{OV_RAW_FEATURES, SV_RAW_FEATURES, SV_SLOTS};
use crate::inputs::SampleArrays;

/// Step of [`OwnedSamples::highway`], s (the paper's).
pub const HIGHWAY_STEP_S: f64 = 0.2;

/// Owned samples: [`SampleBuffers`] (dereferenced to, so `s.ov_hist` reads the buffer) and
/// the time between their points.
#[derive(Debug, Clone)]
pub struct OwnedSamples {
    /// Time between points, s.
    pub step_s: f64,
    /// The arrays, in the cache's layout.
    pub buffers: SampleBuffers,
}

impl Deref for OwnedSamples {
    type Target = SampleBuffers;
    fn deref(&self) -> &SampleBuffers {
        &self.buffers
    }
}

impl DerefMut for OwnedSamples {
    fn deref_mut(&mut self) -> &mut SampleBuffers {
        &mut self.buffers
    }
}

impl OwnedSamples {
    /// Borrowed view.
    pub fn arrays(&self) -> SampleArrays<'_> {
        SampleArrays::from_buffers(&self.buffers, self.step_s)
    }

    /// The time protocol of the samples.
    pub fn protocol(&self) -> TimeProtocol {
        self.arrays().protocol()
    }

    /// Samples `indices`, in that order (every per-sample array sliced alike).
    pub fn select(&self, indices: &[usize]) -> Self {
        let b = &self.buffers;
        let (t, f, s) = (b.history_len, b.future_len, SV_SLOTS);
        fn pick<T: Clone>(v: &[T], per: usize, indices: &[usize]) -> Vec<T> {
            indices
                .iter()
                .flat_map(|&i| v[i * per..(i + 1) * per].iter().cloned())
                .collect()
        }
        Self {
            step_s: self.step_s,
            buffers: SampleBuffers {
                history_len: t,
                future_len: f,
                ov_hist: pick(&b.ov_hist, t * OV_RAW_FEATURES, indices),
                sv_hist: pick(&b.sv_hist, s * t * SV_RAW_FEATURES, indices),
                sv_mask: pick(&b.sv_mask, s, indices),
                sv_hist_valid: pick(&b.sv_hist_valid, s * t, indices),
                sv_id: pick(&b.sv_id, s, indices),
                fut: pick(&b.fut, f * 2, indices),
                recording: pick(&b.recording, 1, indices),
                vehicle_id: pick(&b.vehicle_id, 1, indices),
                t0_frame: pick(&b.t0_frame, 1, indices),
                split: pick(&b.split, 1, indices),
                manoeuvre: pick(&b.manoeuvre, 2, indices),
            },
        }
    }

    /// Highway-like random samples with `history_len` and `future_len` points
    /// [`HIGHWAY_STEP_S`] apart; see [`Self::highway_with`].
    pub fn highway(n: usize, history_len: usize, future_len: usize, seed: u64) -> Self {
        Self::highway_with(
            n,
            TimeProtocol {
                step_s: HIGHWAY_STEP_S,
                history_len,
                future_len,
            },
            seed,
        )
    }

    /// Highway-like random samples of time protocol `p`: the OV drives at 20-35 m/s with a
    /// small random acceleration and lateral drift, SVs sit at their slots' offsets with their
    /// own speeds; about a quarter of the slots are empty. Every sample is in the training
    /// split of recording 0.
    #[allow(clippy::needless_range_loop)]
    pub fn highway_with(n: usize, p: TimeProtocol, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dt = p.step_s as f32;
        let (t, f) = (p.history_len, p.future_len);
        let mut s = Self {
            step_s: p.step_s,
            buffers: SampleBuffers {
                history_len: t,
                future_len: f,
                ov_hist: vec![0.0; n * t * OV_RAW_FEATURES],
                sv_hist: vec![0.0; n * SV_SLOTS * t * SV_RAW_FEATURES],
                sv_mask: vec![0.0; n * SV_SLOTS],
                sv_hist_valid: vec![0.0; n * SV_SLOTS * t],
                sv_id: vec![-1; n * SV_SLOTS],
                fut: vec![0.0; n * f * 2],
                recording: vec![0; n],
                vehicle_id: (0..n as i32).collect(),
                t0_frame: vec![0; n],
                split: vec![0; n],
                manoeuvre: vec![0; n * 2],
            },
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
            // Labels from the motion: a lateral speed above 0.2 m/s is a lane change
            // (positive y is left), braking by the mean speeds as for recorded windows.
            s.manoeuvre[2 * i] = if vy > 0.2 {
                1
            } else if vy < -0.2 {
                2
            } else {
                0
            };
            let span = |tau: f32| f64::from(v * tau + 0.5 * a * tau * tau);
            let (th, tf) = ((t - 1) as f32 * dt, f as f32 * dt);
            s.manoeuvre[2 * i + 1] = trajrisk_data::manoeuvre::longitudinal(
                -span(-th),
                f64::from(th),
                span(tf),
                f64::from(tf),
            );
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
                s.sv_id[i * SV_SLOTS + slot] = (n + i * SV_SLOTS + slot) as i32;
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
