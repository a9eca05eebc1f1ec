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
//! With the manoeuvre head (`[model] manoeuvres = "lateral_longitudinal"`, CS-LSTM(M)): two
//! linear layers on ctx give the lateral (keep, left, right) and longitudinal (normal,
//! braking) class probabilities (softmax), and the decoder's input is ctx followed by the
//! one-hot codes of both classes (`C + 5`). Training conditions the decoder on the window's
//! true manoeuvre and adds both classes' cross-entropy to the path loss; inference decodes
//! all six modes, mode `m = lon * 3 + lat` with probability `p_lat * p_lon`, as `6 * B` rows
//! (mode-major) through the same decoder and head.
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
use trajrisk_data::manoeuvre::{LATERAL, LONGITUDINAL, UNKNOWN};

mod backward;
mod outputs;

/// The social grid of eq. (8): `GRID[row][col]` is the SV slot at that cell, `None` the OV.
/// Rows: (lff, eff, rff), (lf, ef, rf), (la, OV, ra), (lb, eb, rb).
pub const GRID: [[Option<usize>; 3]; 4] = [
    [Some(4), Some(1), Some(8)],
    [Some(3), Some(0), Some(7)],
    [Some(5), None, Some(9)],
    [Some(6), Some(2), Some(10)],
];
const GRID_HW: (usize, usize) = (4, 3);

/// Which forward pass: training's (every SV slot encoded, the decoder conditioned on each
/// window's true manoeuvre, whose label must then be known) or inference's (only the occupied
/// slots encoded, every mode decoded).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pass {
    Training,
    Inference,
}

/// Which loss a training step minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// Eq. (3), per-sample RMSE of the means.
    Rmse,
    /// Eq. (4), bivariate Gaussian NLL summed over the steps.
    Nll,
}

/// Width of the manoeuvre code the decoder reads after the context: one-hot lateral, then
/// one-hot longitudinal.
const CODE: usize = LATERAL.len() + LONGITUDINAL.len();

/// [`Workspace::decoded`]'s entry for a mode the last pass did not decode.
const NOT_DECODED: usize = usize::MAX;

/// The manoeuvre classifiers on the context.
#[derive(Debug, Clone)]
struct ManoeuvreHead {
    lat: Linear,
    lon: Linear,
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
    manoeuvre: Option<ManoeuvreHead>,
    ctx_size: usize,
}

/// Every buffer of one forward/backward over at most `max_rows` samples.
#[derive(Debug, Clone)]
pub struct Workspace {
    max_rows: usize,
    rows: usize,
    /// Modes of the last forward pass: 1 (no head, or the true manoeuvre in training) or all
    /// of them.
    modes: usize,
    /// Per `(mode, row)`, mode-major, the decoder and head row that holds it, or
    /// [`NOT_DECODED`]: the rows decoded, in that order.
    decoded: Vec<usize>,
    /// Rows the decoder and head ran over in the last forward pass.
    decoded_rows: usize,
    /// Inference decodes a sample's modes at least this probable, and its most probable
    /// one whatever its probability (0: every mode; see [`Workspace::decode_modes_above`]).
    min_decoded_probability: f64,
    /// Manoeuvre labels `[rows, 2]` of the batch ([`UNKNOWN`] when not given).
    labels: Vec<u8>,
    /// Class probabilities `[rows, 3]` and `[rows, 2]`; their loss gradients alike.
    lat_p: Vec<f32>,
    lon_p: Vec<f32>,
    dlat: Vec<f32>,
    dlon: Vec<f32>,
    /// Decoder input `[modes * rows, C + 5]` with the manoeuvre head.
    dec_in: Vec<f32>,
    /// Gradient of the context `[rows, C]`, and one classifier's share of it.
    dctx: Vec<f32>,
    dctx_head: Vec<f32>,
    x_ov: Vec<f32>,
    x_sv: Vec<f32>,
    mask: Vec<f32>,
    /// Inference only: the `(row * SV_SLOTS + slot)` of the present SV slots, in order.
    present: Vec<usize>,
    /// The samples' base paths `[rows, F, 2]` (see [`target_base`]), and the base of every
    /// decoded row.
    sample_base: Vec<f32>,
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

impl Workspace {
    /// Makes the inference passes over this workspace decode, of each sample's modes, those
    /// at least `min_probability` probable and the most probable one whatever its
    /// probability (0, the default: every mode; infinity: the most probable alone). The
    /// decoder's cost is that of the rows it runs over; the modes' probabilities are those of
    /// every mode either way.
    pub fn decode_modes_above(&mut self, min_probability: f64) {
        self.min_decoded_probability = min_probability;
    }

    /// The decoder and head row of mode `mode` of sample `row` in the last pass, if decoded.
    fn decoded_row(&self, mode: usize, row: usize) -> Option<usize> {
        let j = self.decoded[mode * self.rows + row];
        (j != NOT_DECODED).then_some(j)
    }
}

impl CspGanLstm {
    /// Which of the last pass's `(mode, row)` pairs the decoder runs over (see
    /// [`Workspace::decode_modes_above`]), in [`Workspace::decoded`]; `ws.modes` and the
    /// class probabilities must be those of the pass.
    fn plan_decoding(&self, ws: &mut Workspace) {
        let (modes, b) = (ws.modes, ws.rows);
        ws.decoded.clear();
        ws.decoded.resize(modes * b, NOT_DECODED);
        let mut next = 0;
        for m in 0..modes {
            for r in 0..b {
                if modes == 1
                    || self.mode_probability(ws, r, m) >= ws.min_decoded_probability
                    || m == self.most_probable_mode(ws, r)
                {
                    ws.decoded[m * b + r] = next;
                    next += 1;
                }
            }
        }
        ws.decoded_rows = next;
    }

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
        let code = if c.manoeuvres.is_none() { 0 } else { CODE };
        let dec = Lstm::new(&mut layout, "dec", ctx_size + code, c.decoder_size);
        let head = GaussianHead::new(&mut layout, "op", c.decoder_size);
        let manoeuvre = (!c.manoeuvres.is_none()).then(|| ManoeuvreHead {
            lat: Linear::new(&mut layout, "op_lat", ctx_size, LATERAL.len()),
            lon: Linear::new(&mut layout, "op_lon", ctx_size, LONGITUDINAL.len()),
        });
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
            manoeuvre,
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

    /// Modes an inference pass predicts: 6 with the manoeuvre head, else 1.
    pub fn modes(&self) -> usize {
        self.config.manoeuvres.modes()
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
        // The decoder and head run over every mode's rows in inference.
        let m = self.modes();
        Workspace {
            max_rows,
            rows: 0,
            modes: 1,
            decoded: Vec::with_capacity(m * b),
            decoded_rows: 0,
            min_decoded_probability: 0.0,
            labels: vec![UNKNOWN; b * 2],
            lat_p: vec![0.0; b * LATERAL.len()],
            lon_p: vec![0.0; b * LONGITUDINAL.len()],
            dlat: vec![0.0; b * LATERAL.len()],
            dlon: vec![0.0; b * LONGITUDINAL.len()],
            dec_in: vec![
                0.0;
                if self.manoeuvre.is_some() {
                    m * b * self.dec.input_size
                } else {
                    0
                }
            ],
            dctx: vec![0.0; b * self.ctx_size],
            dctx_head: vec![0.0; b * self.ctx_size],
            x_ov: vec![0.0; t * b * f_ov],
            x_sv: vec![0.0; t * sv_rows * f_sv],
            mask: vec![0.0; b * s],
            present: Vec::with_capacity(b * s),
            sample_base: vec![0.0; b * f * 2],
            base: vec![0.0; m * b * f * 2],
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
            dec_lstm: self.dec.workspace(f, m * b, true),
            raw: vec![0.0; f * m * b * OUT_COLS],
            out: vec![0.0; f * m * b * OUT_COLS],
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
                &mut ws.sample_base[r * f * 2..(r + 1) * f * 2],
            );
            if let Some(fut) = arrays.fut {
                ws.truth[r * f * 2..(r + 1) * f * 2]
                    .copy_from_slice(&fut[i * f * 2..(i + 1) * f * 2]);
            }
            let labels = arrays
                .manoeuvre
                .map_or([UNKNOWN; 2], |m| [m[2 * i], m[2 * i + 1]]);
            ws.labels[2 * r..2 * r + 2].copy_from_slice(&labels);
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
        self.forward_with(params, norm, arrays, indices, ws, Pass::Training);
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
        self.forward_with(params, norm, arrays, indices, ws, Pass::Inference);
    }

    fn forward_with(
        &self,
        params: &[f32],
        norm: &Normalization,
        arrays: &SampleArrays<'_>,
        indices: &[usize],
        ws: &mut Workspace,
        pass: Pass,
    ) {
        let inference = pass == Pass::Inference;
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
            if inference {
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
        // Manoeuvre classes and the decoder's input.
        let modes = match &self.manoeuvre {
            Some(mh) => {
                let (nl, ng) = (LATERAL.len(), LONGITUDINAL.len());
                mh.lat.forward(params, &ws.ctx[..b * ctx], b, &mut ws.lat_p);
                mh.lon.forward(params, &ws.ctx[..b * ctx], b, &mut ws.lon_p);
                softmax_rows(&mut ws.lat_p[..b * nl], nl);
                softmax_rows(&mut ws.lon_p[..b * ng], ng);
                let modes = if inference { self.modes() } else { 1 };
                ws.modes = modes;
                self.plan_decoding(ws);
                let w = self.dec.input_size;
                for m in 0..modes {
                    for r in 0..b {
                        let Some(j) = ws.decoded_row(m, r) else {
                            continue;
                        };
                        let (lat, lon) = if inference {
                            (m % nl, m / nl)
                        } else {
                            let (lat, lon) = (ws.labels[2 * r], ws.labels[2 * r + 1]);
                            assert!(
                                usize::from(lat) < nl && usize::from(lon) < ng,
                                "training row {r} has no manoeuvre label"
                            );
                            (usize::from(lat), usize::from(lon))
                        };
                        let row = &mut ws.dec_in[j * w..(j + 1) * w];
                        row[..ctx].copy_from_slice(&ws.ctx[r * ctx..(r + 1) * ctx]);
                        row[ctx..].fill(0.0);
                        row[ctx + lat] = 1.0;
                        row[ctx + nl + lon] = 1.0;
                    }
                }
                modes
            }
            None => {
                ws.modes = 1;
                self.plan_decoding(ws);
                1
            }
        };
        let rows = ws.decoded_rows;
        // Decoder and head (eqs. 11-13).
        let dec_input = if self.manoeuvre.is_some() {
            &ws.dec_in[..rows * self.dec.input_size]
        } else {
            &ws.ctx[..b * ctx]
        };
        self.dec.forward(
            params,
            LstmInput::Repeated(dec_input),
            rows,
            &mut ws.dec_lstm,
        );
        // Every decoded row of a sample adds the sample's base.
        for m in 0..modes {
            for r in 0..b {
                if let Some(j) = ws.decoded_row(m, r) {
                    ws.base[j * f * 2..(j + 1) * f * 2]
                        .copy_from_slice(&ws.sample_base[r * f * 2..(r + 1) * f * 2]);
                }
            }
        }
        for (d, v) in ws
            .scale
            .iter_mut()
            .zip(norm.target_scale_m.iter().flatten())
        {
            *d = *v;
        }
        let map = OutputMap {
            base_m: Some(&ws.base[..rows * f * 2]),
            scale_m: &ws.scale,
            min_sigma_m: self.config.min_sigma_m as f32,
        };
        self.head.forward(
            params,
            &ws.dec_lstm.hidden[..f * rows * c.decoder_size],
            f,
            rows,
            map,
            &mut ws.raw,
            &mut ws.out,
        );
    }

    /// The loss of the last training pass ([`Self::forward`]), divided by `norm_rows`, with its
    /// gradient with respect to the head outputs (and the class probabilities) left in the
    /// workspace: the path loss of the decoded (true) manoeuvre plus, with the manoeuvre head,
    /// the cross-entropy of both classes.
    pub fn loss(&self, loss_kind: LossKind, norm_rows: usize, ws: &mut Workspace) -> f64 {
        let (f, b) = (self.config.future_len, ws.rows);
        assert_eq!(ws.modes, 1, "the loss is that of a training pass");
        let n_out = f * b * OUT_COLS;
        let path = match loss_kind {
            LossKind::Rmse => {
                loss::rmse(&ws.out[..n_out], &ws.truth, f, b, norm_rows, &mut ws.dout)
            }
            LossKind::Nll => loss::nll(&ws.out[..n_out], &ws.truth, f, b, norm_rows, &mut ws.dout),
        };
        path + self.manoeuvre_loss(norm_rows, ws)
    }

    /// Cross-entropy of both manoeuvre classes of the last pass against the labels, over
    /// `norm_rows`, with its gradient with respect to the logits in `dlat`/`dlon` (0 without
    /// the head).
    fn manoeuvre_loss(&self, norm_rows: usize, ws: &mut Workspace) -> f64 {
        if self.manoeuvre.is_none() {
            return 0.0;
        }
        let b = ws.rows;
        let inv_n = 1.0 / norm_rows as f64;
        let mut total = 0.0;
        for (col, (p, d)) in [(&ws.lat_p, &mut ws.dlat), (&ws.lon_p, &mut ws.dlon)]
            .into_iter()
            .enumerate()
        {
            let k = p.len() / ws.max_rows;
            for r in 0..b {
                let label = usize::from(ws.labels[2 * r + col]);
                let (p, d) = (&p[r * k..(r + 1) * k], &mut d[r * k..(r + 1) * k]);
                total -= f64::from(p[label].max(f32::MIN_POSITIVE)).ln();
                for (j, (dj, &pj)) in d.iter_mut().zip(p).enumerate() {
                    *dj = ((f64::from(pj) - f64::from(u8::from(j == label))) * inv_n) as f32;
                }
            }
        }
        total * inv_n
    }

    /// Rows of the last forward pass.
    pub fn rows(ws: &Workspace) -> usize {
        ws.rows
    }
}

/// Softmax of each row of `x` (`cols` wide), in place.
fn softmax_rows(x: &mut [f32], cols: usize) {
    for row in x.chunks_exact_mut(cols) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        for v in row.iter_mut() {
            *v = (*v - max).exp();
            sum += *v;
        }
        for v in row.iter_mut() {
            *v /= sum;
        }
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

#[cfg(test)]
mod tests;
