//! Fully connected layer `y = x W^T + b` (weights in PyTorch's `[out, in]` layout).

use crate::gemm::{MatMut, MatRef, matmul};
use crate::params::{Init, ParamLayout, TensorId};

/// A fully connected layer; its parameters live in the model's flat buffer.
#[derive(Debug, Clone)]
pub struct Linear {
    /// Input features.
    pub in_features: usize,
    /// Output features.
    pub out_features: usize,
    weight: TensorId,
    bias: TensorId,
}

impl Linear {
    /// Registers `{name}.weight` `[out, in]` and `{name}.bias` `[out]` with PyTorch's default
    /// initialisation (uniform in `±1/sqrt(in)`).
    pub fn new(
        layout: &mut ParamLayout,
        name: &str,
        in_features: usize,
        out_features: usize,
    ) -> Self {
        let bound = 1.0 / (in_features as f32).sqrt();
        let weight = layout.add(
            format!("{name}.weight"),
            &[out_features, in_features],
            Init::Uniform { bound },
        );
        let bias = layout.add(
            format!("{name}.bias"),
            &[out_features],
            Init::Uniform { bound },
        );
        Self {
            in_features,
            out_features,
            weight,
            bias,
        }
    }

    /// `y [rows, out] = x [rows, in] W^T + b`.
    pub fn forward(&self, params: &[f32], x: &[f32], rows: usize, y: &mut [f32]) {
        let (i, o) = (self.in_features, self.out_features);
        let bias = self.bias.of(params);
        for row in y[..rows * o].chunks_exact_mut(o) {
            row.copy_from_slice(bias);
        }
        matmul(
            MatMut::new(&mut y[..rows * o], rows, o),
            MatRef::new(x, rows, i),
            MatRef::new(self.weight.of(params), o, i).t(),
            true,
        );
    }

    /// Accumulates `dW += dy^T x`, `db += sum_rows dy` into `grads`, and writes
    /// `dx [rows, in] = dy W` when asked for.
    pub fn backward(
        &self,
        params: &[f32],
        grads: &mut [f32],
        x: &[f32],
        dy: &[f32],
        rows: usize,
        dx: Option<&mut [f32]>,
    ) {
        let (i, o) = (self.in_features, self.out_features);
        matmul(
            MatMut::new(self.weight.of_mut(grads), o, i),
            MatRef::new(dy, rows, o).t(),
            MatRef::new(x, rows, i),
            true,
        );
        let db = self.bias.of_mut(grads);
        for row in dy[..rows * o].chunks_exact(o) {
            for (g, &d) in db.iter_mut().zip(row) {
                *g += d;
            }
        }
        if let Some(dx) = dx {
            matmul(
                MatMut::new(&mut dx[..rows * i], rows, i),
                MatRef::new(dy, rows, o),
                MatRef::new(self.weight.of(params), o, i),
                false,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activation::{leaky_relu_backward_inplace, leaky_relu_inplace};
    use crate::gradcheck::{Tolerance, check, random_vec, rng, weighted_sum};

    #[test]
    fn linear_leaky_gradients_match_finite_differences() {
        let mut r = rng(1);
        let mut layout = ParamLayout::default();
        let lin = Linear::new(&mut layout, "fc", 5, 4);
        let mut params = layout.init(&mut r);
        let rows = 3;
        let mut x = random_vec(&mut r, rows * 5, 1.0);
        let w = random_vec(&mut r, rows * 4, 1.0);
        let forward = |p: &[f32], x: &[f32]| {
            let mut y = vec![0.0; rows * 4];
            lin.forward(p, x, rows, &mut y);
            leaky_relu_inplace(&mut y);
            y
        };
        let y = forward(&params, &x);
        let mut dy = w.clone();
        leaky_relu_backward_inplace(&y, &mut dy);
        let mut grads = vec![0.0; layout.len()];
        let mut dx = vec![0.0; rows * 5];
        lin.backward(&params, &mut grads, &x, &dy, rows, Some(&mut dx));
        let x0 = x.clone();
        check(
            "params",
            &mut params,
            &grads,
            |p| weighted_sum(&forward(p, &x0), &w),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 100,
            },
        );
        let p0 = params.clone();
        check(
            "x",
            &mut x,
            &dx,
            |x| weighted_sum(&forward(&p0, x), &w),
            Tolerance {
                eps: 1e-3,
                rel: 1e-2,
                abs: 1e-4,
                max_checks: 100,
            },
        );
    }
}
