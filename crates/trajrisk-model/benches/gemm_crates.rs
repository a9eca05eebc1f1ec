//! `gemm` vs `matrixmultiply` on this model's GEMM shapes (single thread, f32).
//!
//! Run: `cargo bench -p trajrisk-model --bench gemm_crates`. Prints GFLOP/s per shape and crate;
//! this is a plain timing loop (best of several repetitions), not criterion, because it compares
//! two crates on fixed shapes rather than tracking a regression.
#![allow(clippy::unwrap_used, clippy::expect_used, unsafe_code)]

use std::time::Instant;

use trajrisk_model::gemm::{MatMut, MatRef, matmul};

struct Shape {
    name: &'static str,
    m: usize,
    k: usize,
    n: usize,
    /// b is the transpose of a row-major [n, k] weight (PyTorch layout).
    b_transposed: bool,
    /// a is the transpose of a row-major [k, m] matrix (weight-gradient products).
    a_transposed: bool,
}

fn time_it(mut f: impl FnMut()) -> f64 {
    f();
    let mut best = f64::INFINITY;
    for _ in 0..7 {
        let start = Instant::now();
        let mut reps = 0;
        while start.elapsed().as_secs_f64() < 0.05 {
            f();
            reps += 1;
        }
        best = best.min(start.elapsed().as_secs_f64() / reps as f64);
    }
    best
}

fn main() {
    let shapes = [
        Shape {
            name: "sv input proj  [45056x32]x[32x256]",
            m: 45056,
            k: 32,
            n: 256,
            b_transposed: true,
            a_transposed: false,
        },
        Shape {
            name: "sv recurrence  [2816x64]x[64x256]",
            m: 2816,
            k: 64,
            n: 256,
            b_transposed: true,
            a_transposed: false,
        },
        Shape {
            name: "ov recurrence  [256x64]x[64x256]",
            m: 256,
            k: 64,
            n: 256,
            b_transposed: true,
            a_transposed: false,
        },
        Shape {
            name: "dec recurrence [256x128]x[128x512]",
            m: 256,
            k: 128,
            n: 512,
            b_transposed: true,
            a_transposed: false,
        },
        Shape {
            name: "sv dh          [2816x256]x[256x64]",
            m: 2816,
            k: 256,
            n: 64,
            b_transposed: false,
            a_transposed: false,
        },
        Shape {
            name: "sv dW_hh       [256x42240]x[42240x64]",
            m: 256,
            k: 42240,
            n: 64,
            b_transposed: false,
            a_transposed: true,
        },
        Shape {
            name: "scene12 sv rec [132x64]x[64x256]",
            m: 132,
            k: 64,
            n: 256,
            b_transposed: true,
            a_transposed: false,
        },
        Shape {
            name: "scene12 dec    [12x128]x[128x512]",
            m: 12,
            k: 128,
            n: 512,
            b_transposed: true,
            a_transposed: false,
        },
    ];
    println!(
        "{:40} {:>12} {:>16}",
        "shape", "gemm GF/s", "matrixmult GF/s"
    );
    for s in &shapes {
        let a: Vec<f32> = (0..s.m * s.k)
            .map(|i| ((i % 97) as f32 - 48.0) * 0.01)
            .collect();
        let b: Vec<f32> = (0..s.k * s.n)
            .map(|i| ((i % 89) as f32 - 44.0) * 0.01)
            .collect();
        let mut c = vec![0.0f32; s.m * s.n];
        let flops = 2.0 * (s.m * s.k * s.n) as f64;
        let a_view = || {
            if s.a_transposed {
                MatRef::new(&a, s.k, s.m).t()
            } else {
                MatRef::new(&a, s.m, s.k)
            }
        };
        let b_view = || {
            if s.b_transposed {
                MatRef::new(&b, s.n, s.k).t()
            } else {
                MatRef::new(&b, s.k, s.n)
            }
        };
        let t_gemm = time_it(|| matmul(MatMut::new(&mut c, s.m, s.n), a_view(), b_view(), true));
        let (ars, acs) = if s.a_transposed {
            (1, s.m as isize)
        } else {
            (s.k as isize, 1)
        };
        let (brs, bcs) = if s.b_transposed {
            (1, s.k as isize)
        } else {
            (s.n as isize, 1)
        };
        let mut c2 = vec![0.0f32; s.m * s.n];
        let t_mm = time_it(|| unsafe {
            // SAFETY: all strides describe the dense buffers allocated above.
            matrixmultiply::sgemm(
                s.m,
                s.k,
                s.n,
                1.0,
                a.as_ptr(),
                ars,
                acs,
                b.as_ptr(),
                brs,
                bcs,
                1.0,
                c2.as_mut_ptr(),
                s.n as isize,
                1,
            )
        });
        println!(
            "{:40} {:12.1} {:16.1}",
            s.name,
            flops / t_gemm / 1e9,
            flops / t_mm / 1e9
        );
    }
}
