//! The CSP-GAN-LSTM network (eqs. 5-13) over a batch: forward, loss and backward.
//!
//! Data flow for a batch of `B` samples, `T` history and `F` future steps, `S = 11` SV slots:
//!
//! ```text
//! ov_hist [B,T,6] -> select+normalise -> x_ov [T*B, f_ov] -> ov_emb+LeakyReLU -> ov_enc -> h_ov [B,64]
//! sv_hist [B,S,T,12] ->                  x_sv [T*B*S, f_sv] -> sv_emb+LeakyReLU -> sv_enc -> h_sv [B*S,64]
//! ch1: LeakyReLU(dyn_emb(h_ov))                                   [B,32]
//! ch2: grid H [B,4,3,64] (eq. 8, empty slots 0) -> conv 2x2 -> LeakyReLU -> conv 1x2 -> LeakyReLU
//!      -> max-pool (2,1) pad (1,0) -> flatten (PyTorch order)     [B,32]
//! ch3: masked graph attention (h_ov over h_sv)                     [B,32]
//! ctx = ch1 ++ ch2 ++ ch3 -> decoder LSTM (ctx at every step) -> head -> [F*B, 5] in metres
//! ```
//!
//! Sequences are time-major so that each step's rows are contiguous. All SVs of a batch go
//! through the shared encoder in one call. Every buffer lives in [`Workspace`].

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use trajrisk_core::{Gaussian2, Prediction};

use crate::activation::{leaky_relu_backward_inplace, leaky_relu_inplace};
use crate::attention::{AttentionWorkspace, GraphAttention};
use crate::config::{ModelConfig, OV_RAW_FEATURES, SV_RAW_FEATURES, SV_SLOTS};
use crate::conv::{Conv2d, MaxPoolRows};
use crate::head::{GaussianHead, OUT_COLS, OutputMap};
use crate::inputs::{Normalization, SampleArrays, target_base};
use crate::linear::Linear;
use crate::loss;
use crate::lstm::{HiddenGrad, Lstm, LstmInput, LstmWorkspace};
use crate::params::{ParamLayout, TensorSpec};

/// The social grid of eq. (8): `GRID[row][col]` is the SV slot at that cell, `None` the OV.
/// Rows: (lff, eff, rff), (lf, ef, rf), (la, OV, ra), (lb, eb, rb).
pub const GRID: [[Option<usize>; 3]; 4] = [
    [Some(4), Some(1), Some(8)],
    [Some(3), Some(0), Some(7)],
    [Some(5), None, Some(9)],
    [Some(6), Some(2), Some(10)],
];
const GRID_HW: (usize, usize) = (4, 3);

/// Which loss a training step minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// Eq. (3), per-sample RMSE of the means.
    Rmse,
    /// Eq. (4), bivariate Gaussian NLL summed over the steps.
    Nll,
}

#[derive(Debug, Clone)]
struct Social {
    conv1: Conv2d,
    conv2: Conv2d,
    pool: MaxPoolRows,
}

/// The network: its layers and the layout of its parameters. Parameters themselves are a flat
/// `Vec<f32>` owned by the caller (trainer or predictor).
#[derive(Debug, Clone)]
pub struct CspGanLstm {
    /// The configuration it was built from.
    pub config: ModelConfig,
    layout: ParamLayout,
    ov_emb: Linear,
    ov_enc: Lstm,
    sv: Option<(Linear, Lstm)>,
    dyn_emb: Linear,
    social: Option<Social>,
    gat: Option<GraphAttention>,
    dec: Lstm,
    head: GaussianHead,
    ctx_size: usize,
}

/// Every buffer of one forward/backward over at most `max_rows` samples.
#[derive(Debug, Clone)]
pub struct Workspace {
    max_rows: usize,
    rows: usize,
    x_ov: Vec<f32>,
    x_sv: Vec<f32>,
    mask: Vec<f32>,
    /// Inference only: the `(row * SV_SLOTS + slot)` of the present SV slots, in order.
    present: Vec<usize>,
    base: Vec<f32>,
    scale: Vec<f32>,
    truth: Vec<f32>,
    e_ov: Vec<f32>,
    e_sv: Vec<f32>,
    ov_lstm: LstmWorkspace,
    sv_lstm: Option<LstmWorkspace>,
    h_sv: Vec<f32>,
    c1: Vec<f32>,
    grid: Vec<f32>,
    cols1: Vec<f32>,
    conv1: Vec<f32>,
    cols2: Vec<f32>,
    conv2: Vec<f32>,
    pooled: Vec<f32>,
    argmax: Vec<u8>,
    att: Option<AttentionWorkspace>,
    ctx: Vec<f32>,
    dec_lstm: LstmWorkspace,
    raw: Vec<f32>,
    /// Head outputs in metres, time-major `[F * rows, 5]` (see [`OUT_COLS`]).
    pub out: Vec<f32>,
    dout: Vec<f32>,
    draw: Vec<f32>,
    dh_dec: Vec<f32>,
    dctx_part: Vec<f32>,
    dh_ov: Vec<f32>,
    dh_ov_part: Vec<f32>,
    dh_sv: Vec<f32>,
    dgrid: Vec<f32>,
    dconv1: Vec<f32>,
    dconv2: Vec<f32>,
    dcols: Vec<f32>,
}

impl CspGanLstm {
    /// Builds the layers and their parameter layout from a configuration.
    pub fn new(config: &ModelConfig) -> Self {
        let c = config;
        let mut layout = ParamLayout::default();
        let f_ov = c.features.ov_columns().len();
        let f_sv = c.features.sv_columns().len();
        let ov_emb = Linear::new(&mut layout, "ov_emb", f_ov, c.embedding_size);
        let ov_enc = Lstm::new(&mut layout, "ov_enc", c.embedding_size, c.encoder_size);
        let sv = c.channels.uses_svs().then(|| {
            (
                Linear::new(&mut layout, "sv_emb", f_sv, c.embedding_size),
                Lstm::new(&mut layout, "sv_enc", c.embedding_size, c.encoder_size),
            )
        });
        let dyn_emb = Linear::new(&mut layout, "dyn_emb", c.encoder_size, c.dyn_embedding_size);
        let mut ctx_size = c.dyn_embedding_size;
        let social = c.channels.social().then(|| {
            let conv1 = Conv2d::new(
                &mut layout,
                "soc_conv1",
                c.encoder_size,
                c.conv1_depth,
                (2, 2),
                GRID_HW,
            );
            let conv2 = Conv2d::new(
                &mut layout,
                "soc_conv2",
                c.conv1_depth,
                c.conv2_depth,
                (1, 2),
                conv1.output_hw(),
            );
            let pool = MaxPoolRows {
                input_hw: conv2.output_hw(),
                channels: c.conv2_depth,
            };
            let (ph, pw) = pool.output_hw();
            ctx_size += ph * pw * c.conv2_depth;
            Social { conv1, conv2, pool }
        });
        let gat = c.channels.attention().then(|| {
            ctx_size += c.attention_size;
            GraphAttention::new(
                &mut layout,
                "gat_proj",
                c.encoder_size,
                c.attention_size,
                SV_SLOTS,
            )
        });
        let dec = Lstm::new(&mut layout, "dec", ctx_size, c.decoder_size);
        let head = GaussianHead::new(&mut layout, "op", c.decoder_size);
        Self {
            config: c.clone(),
            layout,
            ov_emb,
            ov_enc,
            sv,
            dyn_emb,
            social,
            gat,
            dec,
            head,
            ctx_size,
        }
    }

    /// The named parameter tensors (PyTorch `state_dict` names and shapes).
    pub fn tensor_specs(&self) -> &[TensorSpec] {
        self.layout.specs()
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.layout.len()
    }

    /// Fresh parameters, PyTorch's default initialisation, from `seed`.
    pub fn init_params(&self, seed: u64) -> Vec<f32> {
        self.layout.init(&mut ChaCha8Rng::seed_from_u64(seed))
    }

    /// Size of the decoder's context vector.
    pub fn context_size(&self) -> usize {
        self.ctx_size
    }

    /// Buffers for batches of at most `max_rows` samples.
    pub fn workspace(&self, max_rows: usize) -> Workspace {
        let c = &self.config;
        let (t, f, b) = (c.history_len, c.future_len, max_rows);
        let (e, h, s) = (c.embedding_size, c.encoder_size, SV_SLOTS);
        let f_ov = c.features.ov_columns().len();
        let f_sv = c.features.sv_columns().len();
        let uses_svs = self.sv.is_some();
        let sv_rows = if uses_svs { b * s } else { 0 };
        let (cols_len, conv1_len, conv2_len, pooled_len) = match &self.social {
            Some(so) => {
                let (h1, w1) = so.conv1.output_hw();
                let (h2, w2) = so.conv2.output_hw();
                let (h3, w3) = so.pool.output_hw();
                (
                    so.conv1.cols_len(b).max(so.conv2.cols_len(b)),
                    b * h1 * w1 * so.conv1.out_channels,
                    b * h2 * w2 * so.conv2.out_channels,
                    b * h3 * w3 * so.conv2.out_channels,
                )
            }
            None => (0, 0, 0, 0),
        };
        let grid_len = if self.social.is_some() { b * 12 * h } else { 0 };
        Workspace {
            max_rows,
            rows: 0,
            x_ov: vec![0.0; t * b * f_ov],
            x_sv: vec![0.0; t * sv_rows * f_sv],
            mask: vec![0.0; b * s],
            present: Vec::with_capacity(b * s),
            base: vec![0.0; b * f * 2],
            scale: vec![1.0; f * 2],
            truth: vec![0.0; b * f * 2],
            e_ov: vec![0.0; t * b * e],
            e_sv: vec![0.0; t * sv_rows * e],
            ov_lstm: self.ov_enc.workspace(t, b, false),
            sv_lstm: self
                .sv
                .as_ref()
                .map(|(_, enc)| enc.workspace(t, b * s, false)),
            h_sv: vec![0.0; sv_rows * h],
            c1: vec![0.0; b * c.dyn_embedding_size],
            grid: vec![0.0; grid_len],
            cols1: vec![0.0; cols_len],
            conv1: vec![0.0; conv1_len],
            cols2: vec![0.0; cols_len],
            conv2: vec![0.0; conv2_len],
            pooled: vec![0.0; pooled_len],
            argmax: vec![0; pooled_len],
            att: self.gat.as_ref().map(|g| g.workspace(b)),
            ctx: vec![0.0; b * self.ctx_size],
            dec_lstm: self.dec.workspace(f, b, true),
            raw: vec![0.0; f * b * OUT_COLS],
            out: vec![0.0; f * b * OUT_COLS],
            dout: vec![0.0; f * b * OUT_COLS],
            draw: vec![0.0; f * b * OUT_COLS],
            dh_dec: vec![0.0; f * b * c.decoder_size],
            dctx_part: vec![0.0; b * self.ctx_size.max(c.attention_size)],
            dh_ov: vec![0.0; b * h],
            dh_ov_part: vec![0.0; b * h],
            dh_sv: vec![0.0; sv_rows * h],
            dgrid: vec![0.0; grid_len],
            dconv1: vec![0.0; conv1_len],
            dconv2: vec![0.0; conv2_len.max(pooled_len)],
            dcols: vec![0.0; cols_len],
        }
    }

    /// Copies samples `indices` of `arrays` into the workspace: selected feature columns,
    /// standardised, time-major; absent SV steps stay exactly zero.
    fn gather(
        &self,
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        ws: &mut Workspace,
    ) {
        let c = &self.config;
        let (t, f, b) = (c.history_len, c.future_len, indices.len());
        let ov_cols = c.features.ov_columns();
        let sv_cols = c.features.sv_columns();
        let (f_ov, f_sv) = (ov_cols.len(), sv_cols.len());
        for (r, &i) in indices.iter().enumerate() {
            for step in 0..t {
                let src = &arrays.ov_hist[(i * t + step) * OV_RAW_FEATURES..][..OV_RAW_FEATURES];
                let dst = &mut ws.x_ov[(step * b + r) * f_ov..][..f_ov];
                for (d, &col) in dst.iter_mut().zip(ov_cols) {
                    *d = (src[col] - norm.ov_mean[col]) / norm.ov_std[col];
                }
            }
            ws.mask[r * SV_SLOTS..(r + 1) * SV_SLOTS]
                .copy_from_slice(&arrays.sv_mask[i * SV_SLOTS..(i + 1) * SV_SLOTS]);
            if self.sv.is_some() {
                for s in 0..SV_SLOTS {
                    for step in 0..t {
                        let dst = &mut ws.x_sv[((step * b + r) * SV_SLOTS + s) * f_sv..][..f_sv];
                        if arrays.sv_hist_valid[(i * SV_SLOTS + s) * t + step] > 0.5 {
                            let src = &arrays.sv_hist
                                [((i * SV_SLOTS + s) * t + step) * SV_RAW_FEATURES..]
                                [..SV_RAW_FEATURES];
                            for (d, &col) in dst.iter_mut().zip(sv_cols) {
                                *d = (src[col] - norm.sv_mean[col]) / norm.sv_std[col];
                            }
                        } else {
                            dst.fill(0.0);
                        }
                    }
                }
            }
            target_base(
                norm.target,
                arrays,
                i,
                c.step_s,
                &mut ws.base[r * f * 2..(r + 1) * f * 2],
            );
            if let Some(fut) = arrays.fut {
                ws.truth[r * f * 2..(r + 1) * f * 2]
                    .copy_from_slice(&fut[i * f * 2..(i + 1) * f * 2]);
            }
        }
    }

    /// Forward pass over samples `indices` of `arrays`; the outputs are in `ws.out`, and the
    /// state [`Self::backward`] needs is kept.
    pub fn forward(
        &self,
        params: &[f32],
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        ws: &mut Workspace,
    ) {
        self.forward_pass(params, norm, arrays, indices, ws, false);
    }

    /// The same outputs for inference: the SV encoder runs only over the slots occupied at t0
    /// (an absent slot's state is never read: channel 2 puts zeros in its cell, channel 3
    /// masks it out), so a scene whose targets have a few neighbours each encodes those few
    /// rather than all eleven. Leaves no state for [`Self::backward`].
    pub fn forward_inference(
        &self,
        params: &[f32],
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        ws: &mut Workspace,
    ) {
        self.forward_pass(params, norm, arrays, indices, ws, true);
    }

    fn forward_pass(
        &self,
        params: &[f32],
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        ws: &mut Workspace,
        present_only: bool,
    ) {
        let b = indices.len();
        assert!(
            b <= ws.max_rows,
            "batch of {b} exceeds the workspace's {}",
            ws.max_rows
        );
        ws.rows = b;
        self.gather(norm, arrays, indices, ws);
        let c = &self.config;
        let (t, f, h, s) = (c.history_len, c.future_len, c.encoder_size, SV_SLOTS);
        let e = c.embedding_size;
        // Encoders (eqs. 5-6).
        self.ov_emb.forward(params, &ws.x_ov, t * b, &mut ws.e_ov);
        leaky_relu_inplace(&mut ws.e_ov[..t * b * e]);
        self.ov_enc.forward(
            params,
            LstmInput::Sequence(&ws.e_ov[..t * b * e]),
            b,
            &mut ws.ov_lstm,
        );
        if let (Some((emb, enc)), Some(sv_ws)) = (&self.sv, ws.sv_lstm.as_mut()) {
            if present_only {
                // Move the present slots' rows to the front of each step, in order (a row
                // only ever moves down, so in place), encode those, scatter their states.
                let f_sv = c.features.sv_columns().len();
                ws.present.clear();
                ws.present
                    .extend((0..b * s).filter(|&row| ws.mask[row] > 0.5));
                let m = ws.present.len();
                for step in 0..t {
                    for (j, &row) in ws.present.iter().enumerate() {
                        let (src, dst) = ((step * b * s + row) * f_sv, (step * m + j) * f_sv);
                        ws.x_sv.copy_within(src..src + f_sv, dst);
                    }
                }
                ws.h_sv[..b * s * h].fill(0.0);
                if m > 0 {
                    emb.forward(params, &ws.x_sv, t * m, &mut ws.e_sv);
                    leaky_relu_inplace(&mut ws.e_sv[..t * m * e]);
                    enc.forward(params, LstmInput::Sequence(&ws.e_sv[..t * m * e]), m, sv_ws);
                    let last = sv_ws.last_hidden(m, h);
                    for (j, &row) in ws.present.iter().enumerate() {
                        ws.h_sv[row * h..(row + 1) * h].copy_from_slice(&last[j * h..(j + 1) * h]);
                    }
                }
            } else {
                emb.forward(params, &ws.x_sv, t * b * s, &mut ws.e_sv);
                leaky_relu_inplace(&mut ws.e_sv[..t * b * s * e]);
                enc.forward(
                    params,
                    LstmInput::Sequence(&ws.e_sv[..t * b * s * e]),
                    b * s,
                    sv_ws,
                );
                ws.h_sv[..b * s * h].copy_from_slice(sv_ws.last_hidden(b * s, h));
            }
        }
        let h_ov = ws.ov_lstm.last_hidden(b, h);
        // Channel 1 (eq. 7).
        let d1 = c.dyn_embedding_size;
        self.dyn_emb.forward(params, h_ov, b, &mut ws.c1);
        leaky_relu_inplace(&mut ws.c1[..b * d1]);
        let ctx = self.ctx_size;
        for r in 0..b {
            ws.ctx[r * ctx..r * ctx + d1].copy_from_slice(&ws.c1[r * d1..(r + 1) * d1]);
        }
        let mut offset = d1;
        // Channel 2 (eqs. 8-9).
        if let Some(so) = &self.social {
            let h_ov = ws.ov_lstm.last_hidden(b, h);
            for r in 0..b {
                for (gy, cols) in GRID.iter().enumerate() {
                    for (gx, cell) in cols.iter().enumerate() {
                        let dst = &mut ws.grid[((r * 4 + gy) * 3 + gx) * h..][..h];
                        match *cell {
                            None => dst.copy_from_slice(&h_ov[r * h..(r + 1) * h]),
                            Some(slot) if ws.mask[r * s + slot] > 0.5 => dst.copy_from_slice(
                                &ws.h_sv[(r * s + slot) * h..(r * s + slot + 1) * h],
                            ),
                            Some(_) => dst.fill(0.0),
                        }
                    }
                }
            }
            let n1 = b * so.conv1.output_hw().0 * so.conv1.output_hw().1 * so.conv1.out_channels;
            let n2 = b * so.conv2.output_hw().0 * so.conv2.output_hw().1 * so.conv2.out_channels;
            so.conv1
                .forward(params, &ws.grid, b, &mut ws.cols1, &mut ws.conv1);
            leaky_relu_inplace(&mut ws.conv1[..n1]);
            so.conv2
                .forward(params, &ws.conv1, b, &mut ws.cols2, &mut ws.conv2);
            leaky_relu_inplace(&mut ws.conv2[..n2]);
            so.pool
                .forward(&ws.conv2, b, &mut ws.pooled, &mut ws.argmax);
            let (ph, pw) = so.pool.output_hw();
            let (cells, ch) = (ph * pw, so.pool.channels);
            // PyTorch flattens [B, C, H, W] channel-major; ours is [B, H, W, C].
            for r in 0..b {
                for cell in 0..cells {
                    for k in 0..ch {
                        ws.ctx[r * ctx + offset + k * cells + cell] =
                            ws.pooled[(r * cells + cell) * ch + k];
                    }
                }
            }
            offset += cells * ch;
        }
        // Channel 3 (eq. 10).
        if let (Some(gat), Some(att)) = (&self.gat, ws.att.as_mut()) {
            let h_ov = ws.ov_lstm.last_hidden(b, h);
            gat.forward(params, h_ov, &ws.h_sv, &ws.mask, b, att);
            let a = c.attention_size;
            for r in 0..b {
                ws.ctx[r * ctx + offset..r * ctx + offset + a]
                    .copy_from_slice(&att.out[r * a..(r + 1) * a]);
            }
        }
        // Decoder and head (eqs. 11-13).
        self.dec.forward(
            params,
            LstmInput::Repeated(&ws.ctx[..b * ctx]),
            b,
            &mut ws.dec_lstm,
        );
        for (d, v) in ws
            .scale
            .iter_mut()
            .zip(norm.target_scale_m.iter().flatten())
        {
            *d = *v;
        }
        let map = OutputMap {
            base_m: Some(&ws.base[..b * f * 2]),
            scale_m: &ws.scale,
            min_sigma_m: self.config.min_sigma_m as f32,
        };
        self.head.forward(
            params,
            &ws.dec_lstm.hidden[..f * b * c.decoder_size],
            f,
            b,
            map,
            &mut ws.raw,
            &mut ws.out,
        );
    }

    /// The loss of the last forward pass against its ground truth, divided by `norm_rows`
    /// (the full batch size when the batch is split in shards), with its gradient accumulated
    /// into `grads`. Consumes the forward state: call once per [`Self::forward`].
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        loss_kind: LossKind,
        norm_rows: usize,
        ws: &mut Workspace,
    ) -> f64 {
        let c = &self.config;
        let b = ws.rows;
        let (t, f, h, s, e) = (
            c.history_len,
            c.future_len,
            c.encoder_size,
            SV_SLOTS,
            c.embedding_size,
        );
        let n_out = f * b * OUT_COLS;
        let value = match loss_kind {
            LossKind::Rmse => {
                loss::rmse(&ws.out[..n_out], &ws.truth, f, b, norm_rows, &mut ws.dout)
            }
            LossKind::Nll => loss::nll(&ws.out[..n_out], &ws.truth, f, b, norm_rows, &mut ws.dout),
        };
        let map = OutputMap {
            base_m: Some(&ws.base[..b * f * 2]),
            scale_m: &ws.scale,
            min_sigma_m: self.config.min_sigma_m as f32,
        };
        let dec_h = &ws.dec_lstm.hidden[..f * b * c.decoder_size];
        self.head.backward(
            params,
            grads,
            dec_h,
            f,
            b,
            map,
            &ws.raw,
            &ws.out,
            &ws.dout,
            &mut ws.draw,
            &mut ws.dh_dec,
        );
        let ctx = self.ctx_size;
        self.dec.backward(
            params,
            grads,
            LstmInput::Repeated(&ws.ctx[..b * ctx]),
            b,
            HiddenGrad::All(&ws.dh_dec[..f * b * c.decoder_size]),
            &mut ws.dec_lstm,
            true,
        );
        // ws.dec_lstm.dx is dctx [b, ctx].
        ws.dh_ov[..b * h].fill(0.0);
        if self.sv.is_some() {
            ws.dh_sv[..b * s * h].fill(0.0);
        }
        let h_ov = ws.ov_lstm.last_hidden(b, h);
        // Channel 1.
        let d1 = c.dyn_embedding_size;
        for r in 0..b {
            ws.dctx_part[r * d1..(r + 1) * d1]
                .copy_from_slice(&ws.dec_lstm.dx[r * ctx..r * ctx + d1]);
        }
        leaky_relu_backward_inplace(&ws.c1[..b * d1], &mut ws.dctx_part[..b * d1]);
        self.dyn_emb.backward(
            params,
            grads,
            h_ov,
            &ws.dctx_part[..b * d1],
            b,
            Some(&mut ws.dh_ov_part),
        );
        add(&mut ws.dh_ov[..b * h], &ws.dh_ov_part[..b * h]);
        let mut offset = d1;
        // Channel 2.
        if let Some(so) = &self.social {
            let (ph, pw) = so.pool.output_hw();
            let (cells, ch) = (ph * pw, so.pool.channels);
            let dpooled = &mut ws.dctx_part[..b * cells * ch];
            for r in 0..b {
                for cell in 0..cells {
                    for k in 0..ch {
                        dpooled[(r * cells + cell) * ch + k] =
                            ws.dec_lstm.dx[r * ctx + offset + k * cells + cell];
                    }
                }
            }
            offset += cells * ch;
            let n1 = b * so.conv1.output_hw().0 * so.conv1.output_hw().1 * so.conv1.out_channels;
            let n2 = b * so.conv2.output_hw().0 * so.conv2.output_hw().1 * so.conv2.out_channels;
            so.pool.backward(dpooled, &ws.argmax, b, &mut ws.dconv2);
            leaky_relu_backward_inplace(&ws.conv2[..n2], &mut ws.dconv2[..n2]);
            so.conv2.backward(
                params,
                grads,
                &ws.cols2,
                &ws.dconv2,
                b,
                &mut ws.dcols,
                Some(&mut ws.dconv1),
            );
            leaky_relu_backward_inplace(&ws.conv1[..n1], &mut ws.dconv1[..n1]);
            so.conv1.backward(
                params,
                grads,
                &ws.cols1,
                &ws.dconv1,
                b,
                &mut ws.dcols,
                Some(&mut ws.dgrid),
            );
            for r in 0..b {
                for (gy, cols) in GRID.iter().enumerate() {
                    for (gx, cell) in cols.iter().enumerate() {
                        let src = &ws.dgrid[((r * 4 + gy) * 3 + gx) * h..][..h];
                        match *cell {
                            None => add(&mut ws.dh_ov[r * h..(r + 1) * h], src),
                            Some(slot) if ws.mask[r * s + slot] > 0.5 => add(
                                &mut ws.dh_sv[(r * s + slot) * h..(r * s + slot + 1) * h],
                                src,
                            ),
                            Some(_) => {}
                        }
                    }
                }
            }
        }
        // Channel 3.
        if let (Some(gat), Some(att)) = (&self.gat, ws.att.as_mut()) {
            let a = c.attention_size;
            for r in 0..b {
                ws.dctx_part[r * a..(r + 1) * a]
                    .copy_from_slice(&ws.dec_lstm.dx[r * ctx + offset..r * ctx + offset + a]);
            }
            gat.backward(
                params,
                grads,
                h_ov,
                &ws.h_sv[..b * s * h],
                &ws.dctx_part[..b * a],
                b,
                att,
            );
            add(&mut ws.dh_ov[..b * h], &att.dh_ov[..b * h]);
            add(&mut ws.dh_sv[..b * s * h], &att.dh_sv[..b * s * h]);
        }
        // Encoders.
        if let (Some((emb, enc)), Some(sv_ws)) = (&self.sv, ws.sv_lstm.as_mut()) {
            let e_sv = &ws.e_sv[..t * b * s * e];
            enc.backward(
                params,
                grads,
                LstmInput::Sequence(e_sv),
                b * s,
                HiddenGrad::Last(&ws.dh_sv[..b * s * h]),
                sv_ws,
                true,
            );
            leaky_relu_backward_inplace(e_sv, &mut sv_ws.dx[..t * b * s * e]);
            emb.backward(
                params,
                grads,
                &ws.x_sv,
                &sv_ws.dx[..t * b * s * e],
                t * b * s,
                None,
            );
        }
        let e_ov = &ws.e_ov[..t * b * e];
        self.ov_enc.backward(
            params,
            grads,
            LstmInput::Sequence(e_ov),
            b,
            HiddenGrad::Last(&ws.dh_ov[..b * h]),
            &mut ws.ov_lstm,
            true,
        );
        leaky_relu_backward_inplace(e_ov, &mut ws.ov_lstm.dx[..t * b * e]);
        self.ov_emb.backward(
            params,
            grads,
            &ws.x_ov,
            &ws.ov_lstm.dx[..t * b * e],
            t * b,
            None,
        );
        value
    }

    /// The loss of the last forward pass (no gradients), divided by `norm_rows`.
    pub fn loss(&self, loss_kind: LossKind, norm_rows: usize, ws: &mut Workspace) -> f64 {
        let (f, b) = (self.config.future_len, ws.rows);
        let n_out = f * b * OUT_COLS;
        match loss_kind {
            LossKind::Rmse => {
                loss::rmse(&ws.out[..n_out], &ws.truth, f, b, norm_rows, &mut ws.dout)
            }
            LossKind::Nll => loss::nll(&ws.out[..n_out], &ws.truth, f, b, norm_rows, &mut ws.dout),
        }
    }

    /// Rows of the last forward pass.
    pub fn rows(ws: &Workspace) -> usize {
        ws.rows
    }

    /// The predictions of the last forward pass, one per sample, in the OV frame at t0.
    pub fn predictions(&self, ws: &Workspace) -> Vec<Prediction> {
        let (f, b) = (self.config.future_len, ws.rows);
        (0..b)
            .map(|r| {
                Prediction::gaussian(
                    self.config.step_s,
                    (0..f).map(|k| gaussian_at(&ws.out, k * b + r)).collect(),
                )
            })
            .collect()
    }

    /// The Gaussian of sample `row` at future step `step` of the last forward pass.
    pub fn gaussian(&self, ws: &Workspace, row: usize, step: usize) -> Gaussian2 {
        gaussian_at(&ws.out, step * ws.rows + row)
    }
}

fn gaussian_at(out: &[f32], row: usize) -> Gaussian2 {
    let o = &out[row * OUT_COLS..(row + 1) * OUT_COLS];
    Gaussian2 {
        mu_x_m: o[0] as f64,
        mu_y_m: o[1] as f64,
        sigma_x_m: (o[2] as f64).exp(),
        sigma_y_m: (o[3] as f64).exp(),
        rho: o[4] as f64,
    }
}

fn add(acc: &mut [f32], x: &[f32]) {
    for (a, b) in acc.iter_mut().zip(x) {
        *a += b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Channels, TargetMode};
    use crate::synthetic::OwnedSamples;

    fn setup(channels: Channels, target: TargetMode) -> (CspGanLstm, OwnedSamples, Normalization) {
        let config = ModelConfig {
            channels,
            target,
            ..ModelConfig::tiny()
        };
        let model = CspGanLstm::new(&config);
        let mut samples = OwnedSamples::highway(3, config.history_len, config.future_len, 4);
        // Sample 2 has no SVs at all (a degenerate neighbourhood).
        for s in 0..SV_SLOTS {
            samples.sv_mask[2 * SV_SLOTS + s] = 0.0;
            for step in 0..config.history_len {
                samples.sv_hist_valid[(2 * SV_SLOTS + s) * config.history_len + step] = 0.0;
            }
        }
        let mut norm = Normalization::fit(&samples.arrays(), &[0, 1, 2], &config);
        // Metre-sized target scales keep the NLL well conditioned for finite differences in
        // f32 (the synthetic lateral motion is a few centimetres).
        norm.target_scale_m = vec![[2.0, 0.5]; config.future_len];
        (model, samples, norm)
    }

    fn loss_of(
        model: &CspGanLstm,
        p: &[f32],
        norm: &Normalization,
        s: &OwnedSamples,
        kind: LossKind,
        ws: &mut Workspace,
    ) -> f64 {
        model.forward(p, norm, &s.arrays(), &[0, 1, 2], ws);
        let mut g = vec![0.0; model.num_params()];
        model.backward(p, &mut g, kind, 3, ws)
    }

    const SEED: u64 = 2;

    fn gradient_check(channels: Channels, target: TargetMode, kind: LossKind) {
        let (model, samples, norm) = setup(channels, target);
        // The seed is one whose LeakyReLU and max-pool inputs sit clear of their kinks (finite
        // differences across a kink disagree with any gradient; seeds 1 and 5 have one, with
        // numerics that swing with the step size; 2 and 3 have none).
        let mut params = model.init_params(SEED);
        let mut ws = model.workspace(3);
        model.forward(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut ws);
        let mut grads = vec![0.0; model.num_params()];
        let value = model.backward(&params, &mut grads, kind, 3, &mut ws);
        assert!(value.is_finite());
        let mut ws2 = model.workspace(3);
        // Every tensor, a few coordinates each.
        for spec in model.tensor_specs().to_vec() {
            let stride = (spec.len() / 5).max(1);
            for i in (spec.offset..spec.offset + spec.len()).step_by(stride) {
                // f32 rounding favours a large step, LeakyReLU and max-pool kinks a small one:
                // accept the coordinate when any of the steps agrees with the analytic value.
                let a = grads[i] as f64;
                let orig = params[i];
                let mut numerics = Vec::new();
                for eps in [3e-3f32, 1e-2, 1e-3, 3e-4] {
                    params[i] = orig + eps;
                    let plus = loss_of(&model, &params, &norm, &samples, kind, &mut ws2);
                    params[i] = orig - eps;
                    let minus = loss_of(&model, &params, &norm, &samples, kind, &mut ws2);
                    params[i] = orig;
                    let numeric = (plus - minus) / (2.0 * eps as f64);
                    numerics.push(numeric);
                    if (a - numeric).abs() <= 2e-2 * a.abs().max(numeric.abs()) + 1e-3 {
                        break;
                    }
                }
                let last = numerics.last().copied().unwrap_or(f64::NAN);
                assert!(
                    (a - last).abs() <= 2e-2 * a.abs().max(last.abs()) + 1e-3,
                    "{channels:?} {kind:?} {}[{}]: analytic {a:.5e} numeric {numerics:?}",
                    spec.name,
                    i - spec.offset
                );
            }
        }
    }

    #[test]
    fn full_model_gradients_nll() {
        gradient_check(Channels::All, TargetMode::CvResidual, LossKind::Nll);
    }

    #[test]
    fn full_model_gradients_rmse() {
        gradient_check(Channels::All, TargetMode::Position, LossKind::Rmse);
    }

    #[test]
    fn channel_subsets_gradients() {
        gradient_check(Channels::One, TargetMode::Position, LossKind::Nll);
        gradient_check(Channels::OneTwo, TargetMode::Position, LossKind::Nll);
        gradient_check(Channels::OneThree, TargetMode::CvResidual, LossKind::Nll);
    }

    #[test]
    fn inference_over_present_slots_only_gives_the_training_forward_outputs() {
        // The oracle is the training forward, which encodes all eleven slots. Sample 0 keeps
        // its neighbours, sample 1 loses every other slot, sample 2 has none.
        for channels in [Channels::All, Channels::OneTwo, Channels::OneThree] {
            let (model, mut samples, norm) = setup(channels, TargetMode::CvResidual);
            for slot in (0..SV_SLOTS).step_by(2) {
                samples.sv_mask[SV_SLOTS + slot] = 0.0;
            }
            let params = model.init_params(9);
            let mut full = model.workspace(3);
            let mut compact = model.workspace(3);
            model.forward(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut full);
            model.forward_inference(&params, &norm, &samples.arrays(), &[0, 1, 2], &mut compact);
            let n = model.config.future_len * 3 * OUT_COLS;
            for (a, b) in full.out[..n].iter().zip(&compact.out[..n]) {
                assert!(
                    (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                    "{channels:?}: {a} vs {b}"
                );
            }
            // The compact pass encoded the occupied slots, some but not all of the 33.
            let occupied = samples.sv_mask[..3 * SV_SLOTS]
                .iter()
                .filter(|&&m| m > 0.5)
                .count();
            assert_eq!(compact.present.len(), occupied);
            assert!(occupied > 0 && occupied < 3 * SV_SLOTS, "{occupied}");
        }
    }

    #[test]
    fn parameter_names_mirror_a_state_dict() {
        let model = CspGanLstm::new(&ModelConfig::default());
        let names: Vec<&str> = model
            .tensor_specs()
            .iter()
            .map(|s| s.name.as_str())
            .collect();
        for want in [
            "ov_emb.weight",
            "sv_enc.weight_hh_l0",
            "soc_conv1.weight",
            "gat_proj.weight",
            "dec.bias_ih_l0",
            "op.weight",
        ] {
            assert!(names.contains(&want), "missing {want}");
        }
        let conv1 = model
            .tensor_specs()
            .iter()
            .find(|s| s.name == "soc_conv1.weight")
            .unwrap();
        assert_eq!(conv1.shape, vec![64, 64, 2, 2]);
        // ch1 32 + ch2 16 channels x 2 pooled rows + ch3 32.
        assert_eq!(model.context_size(), 96);
    }

    #[test]
    fn degenerate_batch_stays_finite() {
        // No SVs anywhere and zero motion.
        let config = ModelConfig::tiny();
        let model = CspGanLstm::new(&config);
        let mut s = OwnedSamples::highway(4, config.history_len, config.future_len, 9);
        s.ov_hist.fill(0.0);
        s.sv_hist.fill(0.0);
        s.sv_mask.fill(0.0);
        s.sv_hist_valid.fill(0.0);
        s.fut.fill(0.0);
        let norm = Normalization::fit(&s.arrays(), &[0, 1, 2, 3], &config);
        let params = model.init_params(3);
        let mut ws = model.workspace(4);
        for kind in [LossKind::Rmse, LossKind::Nll] {
            model.forward(&params, &norm, &s.arrays(), &[0, 1, 2, 3], &mut ws);
            let mut g = vec![0.0; model.num_params()];
            let v = model.backward(&params, &mut g, kind, 4, &mut ws);
            assert!(v.is_finite() && g.iter().all(|x| x.is_finite()), "{kind:?}");
        }
    }
}
