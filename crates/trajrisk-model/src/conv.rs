//! 2-D convolution (no padding, stride 1) and max-pooling over the small social grid.
//!
//! Activations are channel-last, `[rows, height, width, channels]`, weights in PyTorch's
//! `[out, in, kh, kw]` layout. The convolution is im2col (a `[rows * positions, in * kh * kw]`
//! matrix in the weight's column order) followed by one GEMM; the grid is 4 x 3, so the copy is
//! cheap next to the product.

use crate::gemm::{MatMut, MatRef, matmul};
use crate::params::{Init, ParamLayout, TensorId};

/// A 2-D convolution layer over a fixed input grid.
#[derive(Debug, Clone)]
pub struct Conv2d {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Kernel height and width.
    pub kernel: (usize, usize),
    /// Input grid height and width.
    pub input_hw: (usize, usize),
    weight: TensorId,
    bias: TensorId,
}

impl Conv2d {
    /// Registers `{name}.weight [out, in, kh, kw]` and `{name}.bias [out]` with PyTorch's default
    /// initialisation (uniform in `±1/sqrt(in * kh * kw)`).
    pub fn new(
        layout: &mut ParamLayout,
        name: &str,
        in_channels: usize,
        out_channels: usize,
        kernel: (usize, usize),
        input_hw: (usize, usize),
    ) -> Self {
        assert!(
            kernel.0 <= input_hw.0 && kernel.1 <= input_hw.1,
            "kernel larger than grid"
        );
        let bound = 1.0 / ((in_channels * kernel.0 * kernel.1) as f32).sqrt();
        let init = Init::Uniform { bound };
        Self {
            in_channels,
            out_channels,
            kernel,
            input_hw,
            weight: layout.add(
                format!("{name}.weight"),
                &[out_channels, in_channels, kernel.0, kernel.1],
                init,
            ),
            bias: layout.add(format!("{name}.bias"), &[out_channels], init),
        }
    }

    /// Output grid height and width.
    pub fn output_hw(&self) -> (usize, usize) {
        (
            self.input_hw.0 - self.kernel.0 + 1,
            self.input_hw.1 - self.kernel.1 + 1,
        )
    }

    fn patch_len(&self) -> usize {
        self.in_channels * self.kernel.0 * self.kernel.1
    }

    /// Length of the im2col buffer for `rows` rows.
    pub fn cols_len(&self, rows: usize) -> usize {
        let (oh, ow) = self.output_hw();
        rows * oh * ow * self.patch_len()
    }

    /// `y [rows, oh, ow, out]` from `x [rows, h, w, in]`; `cols` is scratch of
    /// [`Self::cols_len`], kept for the backward pass.
    pub fn forward(&self, params: &[f32], x: &[f32], rows: usize, cols: &mut [f32], y: &mut [f32]) {
        let (oh, ow) = self.output_hw();
        let (h, w) = self.input_hw;
        let (kh, kw) = self.kernel;
        let (cin, cout, k) = (self.in_channels, self.out_channels, self.patch_len());
        let positions = rows * oh * ow;
        for r in 0..rows {
            for py in 0..oh {
                for px in 0..ow {
                    let patch = &mut cols[((r * oh + py) * ow + px) * k..][..k];
                    for dy in 0..kh {
                        for dx in 0..kw {
                            let src = &x[((r * h + py + dy) * w + px + dx) * cin..][..cin];
                            for (c, &v) in src.iter().enumerate() {
                                patch[(c * kh + dy) * kw + dx] = v;
                            }
                        }
                    }
                }
            }
        }
        let bias = self.bias.of(params);
        for row in y[..positions * cout].chunks_exact_mut(cout) {
            row.copy_from_slice(bias);
        }
        matmul(
            MatMut::new(&mut y[..positions * cout], positions, cout),
            MatRef::new(&cols[..positions * k], positions, k),
            MatRef::new(self.weight.of(params), cout, k).t(),
            true,
        );
    }

    /// Accumulates the parameter gradients and, when asked, writes `dx [rows, h, w, in]`.
    /// `dcols` is scratch of [`Self::cols_len`].
    #[allow(clippy::too_many_arguments)]
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        cols: &[f32],
        dy: &[f32],
        rows: usize,
        dcols: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        let (oh, ow) = self.output_hw();
        let (h, w) = self.input_hw;
        let (kh, kw) = self.kernel;
        let (cin, cout, k) = (self.in_channels, self.out_channels, self.patch_len());
        let positions = rows * oh * ow;
        matmul(
            MatMut::new(self.weight.of_mut(grads), cout, k),
            MatRef::new(&dy[..positions * cout], positions, cout).t(),
            MatRef::new(&cols[..positions * k], positions, k),
            true,
        );
        let db = self.bias.of_mut(grads);
        for row in dy[..positions * cout].chunks_exact(cout) {
            for (a, b) in db.iter_mut().zip(row) {
                *a += b;
            }
        }
        let Some(dx) = dx else { return };
        matmul(
            MatMut::new(&mut dcols[..positions * k], positions, k),
            MatRef::new(&dy[..positions * cout], positions, cout),
            MatRef::new(self.weight.of(params), cout, k),
            false,
        );
        dx[..rows * h * w * cin].fill(0.0);
        for r in 0..rows {
            for py in 0..oh {
                for px in 0..ow {
                    let patch = &dcols[((r * oh + py) * ow + px) * k..][..k];
                    for dy_ in 0..kh {
                        for dx_ in 0..kw {
                            let dst = &mut dx[((r * h + py + dy_) * w + px + dx_) * cin..][..cin];
                            for (c, d) in dst.iter_mut().enumerate() {
                                *d += patch[(c * kh + dy_) * kw + dx_];
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Max-pooling with a `(2, 1)` window, stride `(2, 1)` and one row of padding on top and
/// bottom (CS-LSTM's `MaxPool2d((2, 1), padding=(1, 0))`): output row `q` is the maximum of
/// input rows `2q - 1` and `2q` that exist. Input `[rows, h, w, c]`, output
/// `[rows, h/2 + 1, w, c]`.
#[derive(Debug, Clone, Copy)]
pub struct MaxPoolRows {
    /// Input grid height and width.
    pub input_hw: (usize, usize),
    /// Channels.
    pub channels: usize,
}

impl MaxPoolRows {
    /// Output grid height and width.
    pub fn output_hw(&self) -> (usize, usize) {
        (self.input_hw.0 / 2 + 1, self.input_hw.1)
    }

    /// Pools `x` into `y`, recording in `argmax` which input row won each output.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32], argmax: &mut [u8]) {
        let (h, w) = self.input_hw;
        let (oh, _) = self.output_hw();
        let c = self.channels;
        for r in 0..rows {
            for q in 0..oh {
                for px in 0..w {
                    let out = ((r * oh + q) * w + px) * c;
                    for ch in 0..c {
                        let mut best = f32::NEG_INFINITY;
                        let mut best_row = 0u8;
                        for iy in [2 * q as isize - 1, 2 * q as isize] {
                            if iy >= 0 && (iy as usize) < h {
                                let v = x[((r * h + iy as usize) * w + px) * c + ch];
                                if v > best {
                                    best = v;
                                    best_row = iy as u8;
                                }
                            }
                        }
                        y[out + ch] = best;
                        argmax[out + ch] = best_row;
                    }
                }
            }
        }
    }

    /// Routes `dy` to the winning inputs: `dx` is overwritten.
    pub fn backward(&self, dy: &[f32], argmax: &[u8], rows: usize, dx: &mut [f32]) {
        let (h, w) = self.input_hw;
        let (oh, _) = self.output_hw();
        let c = self.channels;
        dx[..rows * h * w * c].fill(0.0);
        for r in 0..rows {
            for q in 0..oh {
                for px in 0..w {
                    let out = ((r * oh + q) * w + px) * c;
                    for ch in 0..c {
                        let iy = argmax[out + ch] as usize;
                        dx[((r * h + iy) * w + px) * c + ch] += dy[out + ch];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{Tolerance, check, random_vec, rng, weighted_sum};

    #[test]
    fn conv_matches_direct_sum_and_gradients() {
        let mut r = rng(11);
        let mut layout = ParamLayout::default();
        let conv = Conv2d::new(&mut layout, "c", 3, 2, (2, 2), (4, 3));
        let mut params = layout.init(&mut r);
        let rows = 2;
        let (oh, ow) = conv.output_hw();
        let mut x = random_vec(&mut r, rows * 4 * 3 * 3, 1.0);
        let run = |p: &[f32], x: &[f32]| {
            let mut cols = vec![0.0; conv.cols_len(rows)];
            let mut y = vec![0.0; rows * oh * ow * 2];
            conv.forward(p, x, rows, &mut cols, &mut y);
            (cols, y)
        };
        let (cols, y) = run(&params, &x);
        // Direct definition of the cross-correlation in PyTorch's weight layout.
        let wt = conv.weight.of(&params);
        for rr in 0..rows {
            for py in 0..oh {
                for px in 0..ow {
                    for o in 0..2 {
                        let mut s = conv.bias.of(&params)[o];
                        for c in 0..3 {
                            for dy in 0..2 {
                                for dx in 0..2 {
                                    s += wt[((o * 3 + c) * 2 + dy) * 2 + dx]
                                        * x[((rr * 4 + py + dy) * 3 + px + dx) * 3 + c];
                                }
                            }
                        }
                        let got = y[((rr * oh + py) * ow + px) * 2 + o];
                        assert!((got - s).abs() < 1e-5);
                    }
                }
            }
        }
        let w = random_vec(&mut r, y.len(), 1.0);
        let mut grads = vec![0.0; layout.len()];
        let mut dcols = vec![0.0; conv.cols_len(rows)];
        let mut dx = vec![0.0; x.len()];
        conv.backward(
            &params,
            &mut grads,
            &cols,
            &w,
            rows,
            &mut dcols,
            Some(&mut dx),
        );
        let x0 = x.clone();
        check(
            "conv params",
            &mut params,
            &grads,
            |p| weighted_sum(&run(p, &x0).1, &w),
            Tolerance {
                eps: 1e-2,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
        let p0 = params.clone();
        check(
            "conv x",
            &mut x,
            &dx,
            |x| weighted_sum(&run(&p0, x).1, &w),
            Tolerance {
                eps: 1e-2,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 200,
            },
        );
    }

    #[test]
    fn maxpool_pads_like_pytorch_and_routes_gradients() {
        let pool = MaxPoolRows {
            input_hw: (3, 1),
            channels: 2,
        };
        assert_eq!(pool.output_hw(), (2, 1));
        let x = [1.0, -5.0, 2.0, 4.0, -3.0, 7.0];
        let mut y = [0.0; 4];
        let mut arg = [0u8; 4];
        pool.forward(&x, 1, &mut y, &mut arg);
        assert_eq!(y, [1.0, -5.0, 2.0, 7.0]);
        let mut dx = [9.0; 6];
        pool.backward(&[1.0, 2.0, 3.0, 4.0], &arg, 1, &mut dx);
        assert_eq!(dx, [1.0, 2.0, 3.0, 0.0, 0.0, 4.0]);
    }
}
