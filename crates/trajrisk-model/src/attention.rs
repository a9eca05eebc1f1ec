//! Masked graph attention of the OV over its surrounding vehicles (channel 3, eq. 10).
//!
//! One shared projection `W` (a linear layer with bias) maps the encoder states of the OV and
//! the SVs to `p_ov` and `p_i`. The score function is the scaled dot product
//! `e_i = <p_i, p_ov> / sqrt(A)`, `A` the projection size: it has no parameters of its own, and
//! the scaling keeps the softmax out of saturation at initialisation. The softmax runs over the
//! present SVs only; the output is `LeakyReLU(sum_i alpha_i p_i)`, and exactly zero when no SV
//! is present (an empty neighbourhood contributes nothing rather than a NaN).

use crate::activation::{LEAKY_SLOPE, fast_exp};
use crate::linear::Linear;
use crate::params::ParamLayout;

/// The attention layer.
#[derive(Debug, Clone)]
pub struct GraphAttention {
    /// The shared projection `W_GAN` (state size -> projection size).
    pub proj: Linear,
    /// Number of SV slots per row.
    pub slots: usize,
}

/// Buffers of the attention layer for at most `max_rows` rows.
#[derive(Debug, Clone)]
pub struct AttentionWorkspace {
    p_ov: Vec<f32>,
    p_sv: Vec<f32>,
    alpha: Vec<f32>,
    /// Output `[rows, A]`.
    pub out: Vec<f32>,
    dp_ov: Vec<f32>,
    dp_sv: Vec<f32>,
    /// Gradient w.r.t. the OV state `[rows, H]`.
    pub dh_ov: Vec<f32>,
    /// Gradient w.r.t. the SV states `[rows * slots, H]`.
    pub dh_sv: Vec<f32>,
}

impl GraphAttention {
    /// Registers `{name}.weight [A, H]` and `{name}.bias [A]`.
    pub fn new(
        layout: &mut ParamLayout,
        name: &str,
        state: usize,
        proj: usize,
        slots: usize,
    ) -> Self {
        // The backward pass keeps per-row scratch on the stack.
        assert!(
            proj <= 256 && slots <= 64,
            "attention sizes above the stack scratch"
        );
        Self {
            proj: Linear::new(layout, name, state, proj),
            slots,
        }
    }

    /// Buffers for at most `max_rows` rows.
    pub fn workspace(&self, max_rows: usize) -> AttentionWorkspace {
        let (h, a, s) = (self.proj.in_features, self.proj.out_features, self.slots);
        AttentionWorkspace {
            p_ov: vec![0.0; max_rows * a],
            p_sv: vec![0.0; max_rows * s * a],
            alpha: vec![0.0; max_rows * s],
            out: vec![0.0; max_rows * a],
            dp_ov: vec![0.0; max_rows * a],
            dp_sv: vec![0.0; max_rows * s * a],
            dh_ov: vec![0.0; max_rows * h],
            dh_sv: vec![0.0; max_rows * s * h],
        }
    }

    /// `out [rows, A]` from the OV states `[rows, H]`, the SV states `[rows * slots, H]` and the
    /// occupancy mask `[rows, slots]` (1 present, 0 absent).
    pub fn forward(
        &self,
        params: &[f32],
        h_ov: &[f32],
        h_sv: &[f32],
        mask: &[f32],
        rows: usize,
        ws: &mut AttentionWorkspace,
    ) {
        let (a, s) = (self.proj.out_features, self.slots);
        let scale = 1.0 / (a as f32).sqrt();
        self.proj.forward(params, h_ov, rows, &mut ws.p_ov);
        self.proj.forward(params, h_sv, rows * s, &mut ws.p_sv);
        for r in 0..rows {
            let po = &ws.p_ov[r * a..(r + 1) * a];
            let alpha = &mut ws.alpha[r * s..(r + 1) * s];
            let mut max_e = f32::NEG_INFINITY;
            for i in 0..s {
                if mask[r * s + i] > 0.5 {
                    let pi = &ws.p_sv[(r * s + i) * a..(r * s + i + 1) * a];
                    let e = dot(pi, po) * scale;
                    alpha[i] = e;
                    max_e = max_e.max(e);
                }
            }
            let mut total = 0.0;
            for i in 0..s {
                if mask[r * s + i] > 0.5 {
                    alpha[i] = fast_exp(alpha[i] - max_e);
                    total += alpha[i];
                } else {
                    alpha[i] = 0.0;
                }
            }
            if total > 0.0 {
                for v in alpha.iter_mut() {
                    *v /= total;
                }
            }
            let out = &mut ws.out[r * a..(r + 1) * a];
            out.fill(0.0);
            for (i, &w) in alpha.iter().enumerate() {
                if w > 0.0 {
                    let pi = &ws.p_sv[(r * s + i) * a..(r * s + i + 1) * a];
                    for (o, &p) in out.iter_mut().zip(pi) {
                        *o += w * p;
                    }
                }
            }
            for o in out.iter_mut() {
                if *o <= 0.0 {
                    *o *= LEAKY_SLOPE;
                }
            }
        }
    }

    /// Backward from `dout [rows, A]`: accumulates the projection's gradients and writes
    /// `ws.dh_ov` and `ws.dh_sv`.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        h_ov: &[f32],
        h_sv: &[f32],
        dout: &[f32],
        rows: usize,
        ws: &mut AttentionWorkspace,
    ) {
        let (a, s) = (self.proj.out_features, self.slots);
        let scale = 1.0 / (a as f32).sqrt();
        for r in 0..rows {
            let po = &ws.p_ov[r * a..(r + 1) * a];
            let out = &ws.out[r * a..(r + 1) * a];
            let alpha = &ws.alpha[r * s..(r + 1) * s];
            // Gradient at the weighted sum, through the LeakyReLU.
            let mut ds = [0.0f32; 256];
            let ds = &mut ds[..a];
            for ((d, &g), &o) in ds.iter_mut().zip(&dout[r * a..(r + 1) * a]).zip(out) {
                *d = if o > 0.0 { g } else { g * LEAKY_SLOPE };
            }
            // d alpha_i = <ds, p_i>; softmax backward: de_i = alpha_i (dalpha_i - sum_j alpha_j dalpha_j).
            let mut dalpha = [0.0f32; 64];
            let mut mean = 0.0;
            for i in 0..s {
                if alpha[i] > 0.0 {
                    let pi = &ws.p_sv[(r * s + i) * a..(r * s + i + 1) * a];
                    dalpha[i] = dot(ds, pi);
                    mean += alpha[i] * dalpha[i];
                }
            }
            let dpo = &mut ws.dp_ov[r * a..(r + 1) * a];
            dpo.fill(0.0);
            for i in 0..s {
                let dpi = &mut ws.dp_sv[(r * s + i) * a..(r * s + i + 1) * a];
                if alpha[i] > 0.0 {
                    let de = alpha[i] * (dalpha[i] - mean) * scale;
                    let pi = &ws.p_sv[(r * s + i) * a..(r * s + i + 1) * a];
                    for j in 0..a {
                        dpi[j] = alpha[i] * ds[j] + de * po[j];
                        dpo[j] += de * pi[j];
                    }
                } else {
                    dpi.fill(0.0);
                }
            }
        }
        self.proj
            .backward(params, grads, h_ov, &ws.dp_ov, rows, Some(&mut ws.dh_ov));
        self.proj.backward(
            params,
            grads,
            h_sv,
            &ws.dp_sv,
            rows * s,
            Some(&mut ws.dh_sv),
        );
    }
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{Tolerance, check, random_vec, rng, weighted_sum};

    #[test]
    fn gradients_match_finite_differences_with_a_partial_mask() {
        let mut r = rng(5);
        let (rows, h, a, s) = (3, 4, 5, 4);
        let mut layout = ParamLayout::default();
        let att = GraphAttention::new(&mut layout, "gat", h, a, s);
        let mut params = layout.init(&mut r);
        let mut h_ov = random_vec(&mut r, rows * h, 1.0);
        let mut h_sv = random_vec(&mut r, rows * s * h, 1.0);
        // Row 0 full, row 1 partial, row 2 empty.
        let mask = [1., 1., 1., 1., 0., 1., 0., 1., 0., 0., 0., 0.];
        let w = random_vec(&mut r, rows * a, 1.0);
        let mut ws = att.workspace(rows);
        let loss = |p: &[f32], ho: &[f32], hs: &[f32], ws: &mut AttentionWorkspace| {
            att.forward(p, ho, hs, &mask, rows, ws);
            weighted_sum(&ws.out[..rows * a], &w)
        };
        loss(&params, &h_ov, &h_sv, &mut ws);
        assert!(
            ws.out[2 * a..3 * a].iter().all(|&v| v == 0.0),
            "empty row must give zeros"
        );
        let mut grads = vec![0.0; layout.len()];
        att.backward(&params, &mut grads, &h_ov, &h_sv, &w, rows, &mut ws);
        let (dho, dhs) = (
            ws.dh_ov[..rows * h].to_vec(),
            ws.dh_sv[..rows * s * h].to_vec(),
        );
        let mut ws2 = att.workspace(rows);
        let (ho0, hs0) = (h_ov.clone(), h_sv.clone());
        check(
            "gat params",
            &mut params,
            &grads,
            |p| loss(p, &ho0, &hs0, &mut ws2),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
        let p0 = params.clone();
        check(
            "gat h_ov",
            &mut h_ov,
            &dho,
            |x| loss(&p0, x, &hs0, &mut ws2),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
        let ho0 = h_ov.clone();
        check(
            "gat h_sv",
            &mut h_sv,
            &dhs,
            |x| loss(&p0, &ho0, x, &mut ws2),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
        // Absent SVs receive no gradient.
        assert!(dhs[4 * h..5 * h].iter().all(|&v| v == 0.0));
    }
}
