//! Fused single-layer LSTM, forward and backward through time, in PyTorch's gate order
//! (input, forget, cell, output) and parameter layout (`weight_ih_l0 [4H, I]`,
//! `weight_hh_l0 [4H, H]`, `bias_ih_l0`, `bias_hh_l0`).
//!
//! Sequences are time-major: row `t * rows + r` is batch row `r` at step `t`. The forward pass is
//! one GEMM for the input projections of all steps (or one for a repeated input), then per
//! step one GEMM for the recurrence (over the recurrent weights transposed, which the
//! workspace keeps while the parameters stay the same) and one pass of the gate
//! nonlinearities. The backward pass is one GEMM per step for the recurrent gradient, then one
//! GEMM per weight matrix over all steps. All buffers live in [`LstmWorkspace`], allocated once
//! for a maximum row count (the transposed weights at the first call).

use crate::activation::{sigmoid, tanh};
use crate::gemm::{MatMut, MatRef, matmul};
use crate::params::{Init, ParamLayout, TensorId};

/// Rows per product of the recurrence: `gemm` (0.19) packs its left operand, here the
/// transposed weights, once a product has more than 8 microkernel columns (32 rows with
/// AVX2's kernels, 48 with AVX-512's), and packed and in-place products round differently.
const RECURRENT_BLOCK_ROWS: usize = 32;

/// `gates += h_prev w_hh_t` over `h_prev.len() / hidden` rows, in blocks of at most
/// [`RECURRENT_BLOCK_ROWS`] rows, as even as can be (so that a row's gates do not depend on
/// how many rows share the call, but for a call of one row, which `gemm` multiplies by
/// another route).
fn recurrent_product(gates: &mut [f32], h_prev: &[f32], w_hh_t: &[f32], hidden: usize) {
    let g = 4 * hidden;
    let rows = h_prev.len() / hidden;
    let blocks = rows.div_ceil(RECURRENT_BLOCK_ROWS);
    let (base, longer) = (rows / blocks, rows % blocks);
    let mut start = 0;
    for b in 0..blocks {
        let n = base + usize::from(b < longer);
        matmul(
            MatMut::new(&mut gates[start * g..(start + n) * g], n, g),
            MatRef::new(&h_prev[start * hidden..(start + n) * hidden], n, hidden),
            MatRef::new(w_hh_t, hidden, g),
            true,
        );
        start += n;
    }
}

/// An LSTM layer; parameters live in the model's flat buffer.
#[derive(Debug, Clone)]
pub struct Lstm {
    /// Input features.
    pub input_size: usize,
    /// Hidden (and cell) state size.
    pub hidden_size: usize,
    w_ih: TensorId,
    w_hh: TensorId,
    b_ih: TensorId,
    b_hh: TensorId,
}

/// The input of an LSTM call.
#[derive(Debug, Clone, Copy)]
pub enum LstmInput<'a> {
    /// A different input per step, time-major `[steps * rows, input]`.
    Sequence(&'a [f32]),
    /// The same input `[rows, input]` at every step (a decoder fed a fixed context): its
    /// projection is computed once.
    Repeated(&'a [f32]),
}

/// The gradient arriving at the LSTM's hidden outputs.
#[derive(Debug, Clone, Copy)]
pub enum HiddenGrad<'a> {
    /// Only the last step's hidden state is used downstream: `[rows, H]`.
    Last(&'a [f32]),
    /// Every step's hidden state is used: time-major `[steps * rows, H]`.
    All(&'a [f32]),
}

/// Buffers of one LSTM call site, reused across batches.
#[derive(Debug, Clone)]
pub struct LstmWorkspace {
    steps: usize,
    max_rows: usize,
    /// Activated gates `[steps * rows, 4H]`; the backward pass overwrites them with the
    /// gradients of the gate pre-activations.
    gates: Vec<f32>,
    cell: Vec<f32>,
    tanh_cell: Vec<f32>,
    /// Hidden states, time-major `[steps * rows, H]`.
    pub hidden: Vec<f32>,
    xproj: Vec<f32>,
    dh: Vec<f32>,
    dc: Vec<f32>,
    /// Gradient w.r.t. the input (`[steps * rows, I]` for a sequence, `[rows, I]` repeated).
    pub dx: Vec<f32>,
    /// The recurrent weights `[H, 4H]` (transposed from the parameters' `[4H, H]`), and the
    /// parameters they were transposed from: see `LstmWorkspace::refresh_recurrent_weights`.
    w_hh_t: Vec<f32>,
    w_hh_from: Vec<f32>,
}

impl LstmWorkspace {
    /// The hidden state after the last step, `[rows, H]`.
    pub fn last_hidden(&self, rows: usize, hidden_size: usize) -> &[f32] {
        let n = rows * hidden_size;
        &self.hidden[(self.steps - 1) * n..self.steps * n]
    }

    /// The recurrent weights `w_hh` (`[4H, H]`, PyTorch's layout) transposed to `[H, 4H]`, kept
    /// while the parameters stay the same (compared element by element at each call, which
    /// costs a small fraction of one step's product).
    ///
    /// Why: with the gates' dimension contiguous, `gemm` reads the weights in place, where
    /// PyTorch's layout makes it pack all of them again at every step of the recurrence. On
    /// the shapes of a scene's inference, a step of the decoder (22 rows, 128 hidden) takes
    /// about half the time (docs/model.md).
    fn refresh_recurrent_weights(&mut self, w_hh: &[f32], hidden: usize) {
        let g = 4 * hidden;
        debug_assert_eq!(w_hh.len(), g * hidden);
        if self.w_hh_from.as_slice() != w_hh {
            self.w_hh_from.clear();
            self.w_hh_from.extend_from_slice(w_hh);
            self.w_hh_t.resize(g * hidden, 0.0);
            // In tiles, so that neither side strides through the whole matrix at once.
            const TILE: usize = 16;
            for r0 in (0..g).step_by(TILE) {
                for c0 in (0..hidden).step_by(TILE) {
                    for r in r0..(r0 + TILE).min(g) {
                        for c in c0..(c0 + TILE).min(hidden) {
                            self.w_hh_t[c * g + r] = w_hh[r * hidden + c];
                        }
                    }
                }
            }
        }
    }
}

impl Lstm {
    /// Registers the four tensors under `{name}.weight_ih_l0` etc. with PyTorch's initialisation
    /// (uniform in `±1/sqrt(H)`).
    pub fn new(
        layout: &mut ParamLayout,
        name: &str,
        input_size: usize,
        hidden_size: usize,
    ) -> Self {
        let init = Init::Uniform {
            bound: 1.0 / (hidden_size as f32).sqrt(),
        };
        let g = 4 * hidden_size;
        Self {
            input_size,
            hidden_size,
            w_ih: layout.add(format!("{name}.weight_ih_l0"), &[g, input_size], init),
            w_hh: layout.add(format!("{name}.weight_hh_l0"), &[g, hidden_size], init),
            b_ih: layout.add(format!("{name}.bias_ih_l0"), &[g], init),
            b_hh: layout.add(format!("{name}.bias_hh_l0"), &[g], init),
        }
    }

    /// Buffers for calls of `steps` steps over at most `max_rows` rows.
    pub fn workspace(&self, steps: usize, max_rows: usize, repeated_input: bool) -> LstmWorkspace {
        let (h, i) = (self.hidden_size, self.input_size);
        let n = steps * max_rows;
        LstmWorkspace {
            steps,
            max_rows,
            gates: vec![0.0; n * 4 * h],
            cell: vec![0.0; n * h],
            tanh_cell: vec![0.0; n * h],
            hidden: vec![0.0; n * h],
            xproj: vec![0.0; if repeated_input { max_rows * 4 * h } else { 0 }],
            dh: vec![0.0; max_rows * h],
            dc: vec![0.0; max_rows * h],
            dx: vec![0.0; if repeated_input { max_rows * i } else { n * i }],
            w_hh_t: Vec::new(),
            w_hh_from: Vec::new(),
        }
    }

    fn fill_bias(&self, params: &[f32], out: &mut [f32]) {
        let (b_ih, b_hh) = (self.b_ih.of(params), self.b_hh.of(params));
        let g = 4 * self.hidden_size;
        let first = &mut out[..g];
        for ((o, a), b) in first.iter_mut().zip(b_ih).zip(b_hh) {
            *o = a + b;
        }
        let (first, rest) = out.split_at_mut(g);
        for row in rest.chunks_exact_mut(g) {
            row.copy_from_slice(first);
        }
    }

    /// Runs `steps` steps from zero state over `rows` rows; the hidden states end up in
    /// `ws.hidden`.
    pub fn forward(
        &self,
        params: &[f32],
        input: LstmInput<'_>,
        rows: usize,
        ws: &mut LstmWorkspace,
    ) {
        debug_assert!(rows <= ws.max_rows);
        let (h, i, steps) = (self.hidden_size, self.input_size, ws.steps);
        let g = 4 * h;
        let w_ih = MatRef::new(self.w_ih.of(params), g, i).t();
        if steps > 1 {
            ws.refresh_recurrent_weights(self.w_hh.of(params), h);
        }
        let gates = &mut ws.gates[..steps * rows * g];
        match input {
            LstmInput::Sequence(x) => {
                self.fill_bias(params, gates);
                matmul(
                    MatMut::new(gates, steps * rows, g),
                    MatRef::new(x, steps * rows, i),
                    w_ih,
                    true,
                );
            }
            LstmInput::Repeated(x) => {
                let xp = &mut ws.xproj[..rows * g];
                self.fill_bias(params, xp);
                matmul(
                    MatMut::new(xp, rows, g),
                    MatRef::new(x, rows, i),
                    w_ih,
                    true,
                );
            }
        }
        for t in 0..steps {
            let gates_t = &mut ws.gates[t * rows * g..(t + 1) * rows * g];
            if let LstmInput::Repeated(_) = input {
                gates_t.copy_from_slice(&ws.xproj[..rows * g]);
            }
            let (h_prev, h_rest) = ws.hidden.split_at_mut(t * rows * h);
            let (c_prev, c_rest) = ws.cell.split_at_mut(t * rows * h);
            if t > 0 {
                let h_prev = &h_prev[(t - 1) * rows * h..t * rows * h];
                recurrent_product(gates_t, h_prev, &ws.w_hh_t, h);
            }
            let c_prev = (t > 0).then(|| &c_prev[(t - 1) * rows * h..]);
            cell_forward(
                h,
                rows,
                gates_t,
                c_prev,
                &mut c_rest[..rows * h],
                &mut ws.tanh_cell[t * rows * h..(t + 1) * rows * h],
                &mut h_rest[..rows * h],
            );
        }
    }

    /// Backpropagates through time. Accumulates the parameter gradients into `grads` and, when
    /// `want_dx`, writes the input gradient to `ws.dx`. Consumes the forward state of `ws`
    /// (the gates are overwritten), so call it once per forward.
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        input: LstmInput<'_>,
        rows: usize,
        dh_out: HiddenGrad<'_>,
        ws: &mut LstmWorkspace,
        want_dx: bool,
    ) {
        let (h, i, steps) = (self.hidden_size, self.input_size, ws.steps);
        let g = 4 * h;
        let n = rows * h;
        let w_hh = MatRef::new(self.w_hh.of(params), g, h);
        let dh = &mut ws.dh[..n];
        let dc = &mut ws.dc[..n];
        dh.fill(0.0);
        dc.fill(0.0);
        for t in (0..steps).rev() {
            match dh_out {
                HiddenGrad::Last(d) if t == steps - 1 => {
                    for (a, b) in dh.iter_mut().zip(&d[..n]) {
                        *a += b;
                    }
                }
                HiddenGrad::All(d) => {
                    for (a, b) in dh.iter_mut().zip(&d[t * n..(t + 1) * n]) {
                        *a += b;
                    }
                }
                HiddenGrad::Last(_) => {}
            }
            let c_prev = (t > 0).then(|| &ws.cell[(t - 1) * n..t * n]);
            let gates_t = &mut ws.gates[t * rows * g..(t + 1) * rows * g];
            cell_backward(
                h,
                rows,
                gates_t,
                c_prev,
                &ws.tanh_cell[t * n..(t + 1) * n],
                dh,
                dc,
            );
            if t > 0 {
                matmul(
                    MatMut::new(dh, rows, h),
                    MatRef::new(gates_t, rows, g),
                    w_hh,
                    false,
                );
            }
        }
        let dgates = &ws.gates[..steps * rows * g];
        if steps > 1 {
            let k = (steps - 1) * rows;
            matmul(
                MatMut::new(self.w_hh.of_mut(grads), g, h),
                MatRef::new(&dgates[rows * g..], k, g).t(),
                MatRef::new(&ws.hidden[..k * h], k, h),
                true,
            );
        }
        // Bias gradient: the column sums of the gate gradients, the same for both biases.
        add_column_sums(self.b_ih.of_mut(grads), dgates, g);
        add_column_sums(self.b_hh.of_mut(grads), dgates, g);
        match input {
            LstmInput::Sequence(x) => {
                matmul(
                    MatMut::new(self.w_ih.of_mut(grads), g, i),
                    MatRef::new(dgates, steps * rows, g).t(),
                    MatRef::new(x, steps * rows, i),
                    true,
                );
                if want_dx {
                    matmul(
                        MatMut::new(&mut ws.dx[..steps * rows * i], steps * rows, i),
                        MatRef::new(dgates, steps * rows, g),
                        MatRef::new(self.w_ih.of(params), g, i),
                        false,
                    );
                }
            }
            LstmInput::Repeated(x) => {
                let dgx = &mut ws.xproj[..rows * g];
                dgx.copy_from_slice(&dgates[..rows * g]);
                for t in 1..steps {
                    for (a, b) in dgx
                        .iter_mut()
                        .zip(&dgates[t * rows * g..(t + 1) * rows * g])
                    {
                        *a += b;
                    }
                }
                matmul(
                    MatMut::new(self.w_ih.of_mut(grads), g, i),
                    MatRef::new(dgx, rows, g).t(),
                    MatRef::new(x, rows, i),
                    true,
                );
                if want_dx {
                    matmul(
                        MatMut::new(&mut ws.dx[..rows * i], rows, i),
                        MatRef::new(dgx, rows, g),
                        MatRef::new(self.w_ih.of(params), g, i),
                        false,
                    );
                }
            }
        }
    }
}

/// `acc[j] += sum_r m[r * cols + j]`.
fn add_column_sums(acc: &mut [f32], m: &[f32], cols: usize) {
    for row in m.chunks_exact(cols) {
        for (a, b) in acc.iter_mut().zip(row) {
            *a += b;
        }
    }
}

/// Runs the cell kernels with the widest vector unit the CPU has. The kernels are element-wise
/// (no reductions), so every variant gives bit-identical results.
#[allow(unsafe_code)]
mod dispatch {
    macro_rules! multiversion {
        ($name:ident, $generic:path, ($($arg:ident: $ty:ty),*)) => {
            pub(super) fn $name($($arg: $ty),*) {
                #[cfg(target_arch = "x86_64")]
                {
                    #[target_feature(enable = "avx512f")]
                    fn avx512($($arg: $ty),*) {
                        $generic($($arg),*)
                    }
                    #[target_feature(enable = "avx2,fma")]
                    fn avx2($($arg: $ty),*) {
                        $generic($($arg),*)
                    }
                    if std::arch::is_x86_feature_detected!("avx512f") {
                        // SAFETY: the CPU was just checked to support AVX-512F.
                        return unsafe { avx512($($arg),*) };
                    }
                    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                        // SAFETY: the CPU was just checked to support AVX2 and FMA.
                        return unsafe { avx2($($arg),*) };
                    }
                }
                $generic($($arg),*)
            }
        };
    }

    multiversion!(cell_forward, super::cell_forward_generic, (h: usize, rows: usize, gates: &mut [f32], c_prev: Option<&[f32]>, c: &mut [f32], tanh_c: &mut [f32], hidden: &mut [f32]));
    multiversion!(cell_backward, super::cell_backward_generic, (h: usize, rows: usize, gates: &mut [f32], c_prev: Option<&[f32]>, tanh_c: &[f32], dh: &[f32], dc: &mut [f32]));
}

use dispatch::{cell_backward, cell_forward};

/// One step of the gate nonlinearities and the cell update, for all rows, written as flat
/// loops over contiguous slices so that the compiler vectorises them.
#[inline(always)]
fn cell_forward_generic(
    h: usize,
    rows: usize,
    gates: &mut [f32],
    c_prev: Option<&[f32]>,
    c: &mut [f32],
    tanh_c: &mut [f32],
    hidden: &mut [f32],
) {
    for r in 0..rows {
        let gr = &mut gates[r * 4 * h..(r + 1) * 4 * h];
        let (ifg, go) = gr.split_at_mut(3 * h);
        let (i_f, gg) = ifg.split_at_mut(2 * h);
        activate_sigmoid(i_f);
        activate_tanh(gg);
        activate_sigmoid(go);
        let (gi, gf) = i_f.split_at(h);
        let cr = &mut c[r * h..(r + 1) * h];
        match c_prev {
            Some(cp) => {
                let cp = &cp[r * h..(r + 1) * h];
                for j in 0..h {
                    cr[j] = gf[j] * cp[j] + gi[j] * gg[j];
                }
            }
            None => {
                for j in 0..h {
                    cr[j] = gi[j] * gg[j];
                }
            }
        }
        let tr = &mut tanh_c[r * h..(r + 1) * h];
        tr.copy_from_slice(cr);
        activate_tanh(tr);
        let hr = &mut hidden[r * h..(r + 1) * h];
        for j in 0..h {
            hr[j] = go[j] * tr[j];
        }
    }
}

#[inline(always)]
fn activate_sigmoid(x: &mut [f32]) {
    for v in x {
        *v = sigmoid(*v);
    }
}

#[inline(always)]
fn activate_tanh(x: &mut [f32]) {
    for v in x {
        *v = tanh(*v);
    }
}

/// Backward of one step: turns the activated gates into the gradients of their
/// pre-activations, given the gradient `dh` at this step's hidden output (consumed) and
/// `dc` flowing back from the next step (updated to the gradient w.r.t. `c_{t-1}`).
#[inline(always)]
fn cell_backward_generic(
    h: usize,
    rows: usize,
    gates: &mut [f32],
    c_prev: Option<&[f32]>,
    tanh_c: &[f32],
    dh: &[f32],
    dc: &mut [f32],
) {
    for r in 0..rows {
        let gr = &mut gates[r * 4 * h..(r + 1) * 4 * h];
        let (gi, rest) = gr.split_at_mut(h);
        let (gf, rest) = rest.split_at_mut(h);
        let (gg, go) = rest.split_at_mut(h);
        let tr = &tanh_c[r * h..(r + 1) * h];
        let dhr = &dh[r * h..(r + 1) * h];
        let dcr = &mut dc[r * h..(r + 1) * h];
        for j in 0..h {
            let (i, f, g, o, tc) = (gi[j], gf[j], gg[j], go[j], tr[j]);
            let cp = match c_prev {
                Some(cp) => cp[r * h + j],
                None => 0.0,
            };
            let d_o = dhr[j] * tc;
            let d_c = dcr[j] + dhr[j] * o * (1.0 - tc * tc);
            gi[j] = d_c * g * i * (1.0 - i);
            gf[j] = d_c * cp * f * (1.0 - f);
            gg[j] = d_c * i * (1.0 - g * g);
            go[j] = d_o * o * (1.0 - o);
            dcr[j] = d_c * f;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{Tolerance, check, random_vec, rng, weighted_sum};

    fn run_check(repeated: bool, all_hidden: bool) {
        let mut r = rng(7);
        let (steps, rows, i, h) = (4, 3, 5, 6);
        let mut layout = ParamLayout::default();
        let lstm = Lstm::new(&mut layout, "enc", i, h);
        let mut params = layout.init(&mut r);
        for p in &mut params {
            *p *= 2.0; // Larger weights exercise the saturating parts of the gates.
        }
        let x_len = if repeated { rows * i } else { steps * rows * i };
        let mut x = random_vec(&mut r, x_len, 1.0);
        let w_len = if all_hidden {
            steps * rows * h
        } else {
            rows * h
        };
        let w = random_vec(&mut r, w_len, 1.0);
        let mut ws = lstm.workspace(steps, rows, repeated);
        let input = |x: &[f32]| -> Vec<f32> { x.to_vec() };
        let loss = |p: &[f32], x: &[f32], ws: &mut LstmWorkspace| {
            let x = input(x);
            let inp = if repeated {
                LstmInput::Repeated(&x)
            } else {
                LstmInput::Sequence(&x)
            };
            lstm.forward(p, inp, rows, ws);
            let out = if all_hidden {
                &ws.hidden[..steps * rows * h]
            } else {
                ws.last_hidden(rows, h)
            };
            weighted_sum(out, &w)
        };
        loss(&params, &x, &mut ws);
        let mut grads = vec![0.0; layout.len()];
        let inp = if repeated {
            LstmInput::Repeated(&x)
        } else {
            LstmInput::Sequence(&x)
        };
        let dh = if all_hidden {
            HiddenGrad::All(&w)
        } else {
            HiddenGrad::Last(&w)
        };
        lstm.backward(&params, &mut grads, inp, rows, dh, &mut ws, true);
        let dx = ws.dx[..x_len].to_vec();
        let mut ws2 = lstm.workspace(steps, rows, repeated);
        let x0 = x.clone();
        check(
            "lstm params",
            &mut params,
            &grads,
            |p| loss(p, &x0, &mut ws2),
            Tolerance {
                eps: 1e-2,
                rel: 2e-2,
                abs: 2e-4,
                max_checks: 400,
            },
        );
        let p0 = params.clone();
        check(
            "lstm x",
            &mut x,
            &dx,
            |x| loss(&p0, x, &mut ws2),
            Tolerance {
                eps: 1e-2,
                rel: 2e-2,
                abs: 2e-4,
                max_checks: 400,
            },
        );
    }

    #[test]
    fn sequence_input_all_hidden_gradients() {
        run_check(false, true);
    }

    #[test]
    fn sequence_input_last_hidden_gradients() {
        run_check(false, false);
    }

    #[test]
    fn repeated_input_gradients() {
        run_check(true, true);
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn matches_a_naive_scalar_lstm_when_its_parameters_change_between_calls() {
        let mut r = rng(3);
        // More rows than one product of the recurrence takes, in uneven blocks.
        let (steps, rows, i, h) = (3, RECURRENT_BLOCK_ROWS + 5, 4, 3);
        let mut layout = ParamLayout::default();
        let lstm = Lstm::new(&mut layout, "enc", i, h);
        let mut params = layout.init(&mut r);
        let x = random_vec(&mut r, steps * rows * i, 1.0);
        // One workspace for every call, as training reuses it while the optimiser updates the
        // parameters in place.
        let mut ws = lstm.workspace(steps, rows, false);
        for call in 0..3 {
            if call == 2 {
                // An update of the recurrent weights alone.
                for w in lstm.w_hh.of_mut(&mut params) {
                    *w = -0.5 * *w + 0.05;
                }
            } else if call == 1 {
                for w in params.iter_mut() {
                    *w *= 1.3;
                }
            }
            lstm.forward(&params, LstmInput::Sequence(&x), rows, &mut ws);
            let (w_ih, w_hh) = (lstm.w_ih.of(&params), lstm.w_hh.of(&params));
            let (b_ih, b_hh) = (lstm.b_ih.of(&params), lstm.b_hh.of(&params));
            let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
            for row in 0..rows {
                let (mut hs, mut cs) = (vec![0.0f64; h], vec![0.0f64; h]);
                for t in 0..steps {
                    let xt = &x[(t * rows + row) * i..(t * rows + row + 1) * i];
                    let pre: Vec<f64> = (0..4 * h)
                        .map(|k| {
                            (b_ih[k] + b_hh[k]) as f64
                                + (0..i)
                                    .map(|q| w_ih[k * i + q] as f64 * xt[q] as f64)
                                    .sum::<f64>()
                                + (0..h).map(|q| w_hh[k * h + q] as f64 * hs[q]).sum::<f64>()
                        })
                        .collect();
                    for j in 0..h {
                        let (ig, fg, gg, og) = (
                            sig(pre[j]),
                            sig(pre[h + j]),
                            pre[2 * h + j].tanh(),
                            sig(pre[3 * h + j]),
                        );
                        cs[j] = fg * cs[j] + ig * gg;
                        hs[j] = og * cs[j].tanh();
                    }
                    for j in 0..h {
                        let got = ws.hidden[(t * rows + row) * h + j] as f64;
                        assert!(
                            (got - hs[j]).abs() < 1e-5,
                            "call {call} t {t} row {row} j {j}: {got} vs {}",
                            hs[j]
                        );
                    }
                }
            }
        }
    }
}
