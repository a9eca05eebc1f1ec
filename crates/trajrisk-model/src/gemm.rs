//! Safe, shape-checked matrix products over the `gemm` crate.
//!
//! `unsafe` here because `gemm::gemm` takes raw pointers and strides (the crate's only other
//! `unsafe` is the CPU-feature dispatch of the LSTM cell kernels in `lstm.rs`). The wrappers
//! check that every index the product touches lies inside its slice, so that the safe API
//! cannot reach outside the buffers whatever the arguments.
//!
//! `gemm` was picked over `matrixmultiply` on this model's shapes (see `benches/gemm_crates.rs`
//! and docs/model.md for the figures).
#![allow(unsafe_code)]

/// A read-only strided matrix view: element `(r, c)` is `data[r * row_stride + c * col_stride]`.
#[derive(Debug, Clone, Copy)]
pub struct MatRef<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

/// A mutable strided matrix view, laid out like [`MatRef`].
#[derive(Debug)]
pub struct MatMut<'a> {
    data: &'a mut [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

fn extent(rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> usize {
    if rows == 0 || cols == 0 {
        0
    } else {
        (rows - 1) * row_stride + (cols - 1) * col_stride + 1
    }
}

impl<'a> MatRef<'a> {
    /// A dense row-major `rows x cols` matrix at the start of `data`.
    pub fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols, 1)
    }

    /// A general strided view.
    pub fn strided(
        data: &'a [f32],
        rows: usize,
        cols: usize,
        row_stride: usize,
        col_stride: usize,
    ) -> Self {
        assert!(
            extent(rows, cols, row_stride, col_stride) <= data.len(),
            "matrix view {rows}x{cols} (strides {row_stride}, {col_stride}) exceeds a slice of {}",
            data.len()
        );
        Self {
            data,
            rows,
            cols,
            row_stride,
            col_stride,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        Self {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
        }
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }
}

impl<'a> MatMut<'a> {
    /// A dense row-major `rows x cols` matrix at the start of `data`.
    pub fn new(data: &'a mut [f32], rows: usize, cols: usize) -> Self {
        Self::strided(data, rows, cols, cols, 1)
    }

    /// A general strided view. Strides must not make two elements alias (checked in debug builds).
    pub fn strided(
        data: &'a mut [f32],
        rows: usize,
        cols: usize,
        row_stride: usize,
        col_stride: usize,
    ) -> Self {
        assert!(
            extent(rows, cols, row_stride, col_stride) <= data.len(),
            "matrix view {rows}x{cols} (strides {row_stride}, {col_stride}) exceeds a slice of {}",
            data.len()
        );
        // Aliasing destination elements would make the product order-dependent.
        assert!(
            rows <= 1
                || cols <= 1
                || (row_stride >= cols * col_stride)
                || (col_stride >= rows * row_stride),
            "destination strides alias"
        );
        assert!(
            rows <= 1 || row_stride > 0,
            "destination row stride is zero"
        );
        assert!(
            cols <= 1 || col_stride > 0,
            "destination column stride is zero"
        );
        Self {
            data,
            rows,
            cols,
            row_stride,
            col_stride,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        Self {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
        }
    }
}

/// `dst = a * b` (or `dst += a * b` when `accumulate`), single-threaded.
///
/// Panics when the shapes do not agree; shapes are programming invariants of the layers, never
/// data-dependent.
pub fn matmul(dst: MatMut<'_>, a: MatRef<'_>, b: MatRef<'_>, accumulate: bool) {
    matmul_threads(dst, a, b, accumulate, 1);
}

/// [`matmul`] split over `threads` rayon threads inside the product (1 = none).
pub fn matmul_threads(
    dst: MatMut<'_>,
    a: MatRef<'_>,
    b: MatRef<'_>,
    accumulate: bool,
    threads: usize,
) {
    assert_eq!(a.rows, dst.rows, "matmul: rows of a and dst differ");
    assert_eq!(b.cols, dst.cols, "matmul: columns of b and dst differ");
    assert_eq!(a.cols, b.rows, "matmul: inner dimensions differ");
    let (m, n, k) = (dst.rows, dst.cols, a.cols);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                for c in 0..n {
                    dst.data[r * dst.row_stride + c * dst.col_stride] = 0.0;
                }
            }
        }
        return;
    }
    let parallelism = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the constructors checked that the last element each view addresses,
    // (rows-1)*row_stride + (cols-1)*col_stride, lies inside its slice, and strides are
    // non-negative, so every element gemm reads or writes is inside `a.data`, `b.data` or
    // `dst.data`. `dst` is borrowed mutably, so it cannot alias `a` or `b`; its strides were
    // checked not to alias its own elements. The shapes were checked above.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.data.as_mut_ptr(),
            dst.col_stride as isize,
            dst.row_stride as isize,
            accumulate,
            a.data.as_ptr(),
            a.col_stride as isize,
            a.row_stride as isize,
            b.data.as_ptr(),
            b.col_stride as isize,
            b.row_stride as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut out = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                out[i * n + j] = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            }
        }
        out
    }

    #[test]
    fn matches_naive_product_with_transposes_and_accumulation() {
        let (m, k, n) = (7, 5, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let want = naive(&a, &b, m, k, n);
        let mut c = vec![1.0; m * n];
        matmul(
            MatMut::new(&mut c, m, n),
            MatRef::new(&a, m, k),
            MatRef::new(&b, k, n),
            true,
        );
        for (x, w) in c.iter().zip(&want) {
            assert!((x - (w + 1.0)).abs() < 1e-5);
        }
        // b stored transposed ([n, k]) and used through `t()`.
        let mut bt = vec![0.0; n * k];
        for p in 0..k {
            for j in 0..n {
                bt[j * k + p] = b[p * n + j];
            }
        }
        let mut c2 = vec![9.0; m * n];
        matmul(
            MatMut::new(&mut c2, m, n),
            MatRef::new(&a, m, k),
            MatRef::new(&bt, n, k).t(),
            false,
        );
        for (x, w) in c2.iter().zip(&want) {
            assert!((x - w).abs() < 1e-5);
        }
    }

    #[test]
    fn matches_naive_product_over_many_shapes_and_layouts() {
        let mut failures = Vec::new();
        for &(m, k, n) in &[
            (4, 12, 6),
            (12, 4, 20),
            (3, 5, 4),
            (1, 7, 1),
            (17, 33, 9),
            (64, 3, 5),
            (5, 130, 7),
        ] {
            for ta in [false, true] {
                for tb in [false, true] {
                    for acc in [false, true] {
                        let a: Vec<f32> = (0..m * k)
                            .map(|i| ((i * 7919) % 23) as f32 * 0.1 - 1.1)
                            .collect();
                        let b: Vec<f32> = (0..k * n)
                            .map(|i| ((i * 104729) % 19) as f32 * 0.1 - 0.9)
                            .collect();
                        // Logical A [m,k], B [k,n]; stored transposed when asked.
                        let a_store: Vec<f32> = if ta {
                            (0..k * m).map(|q| a[(q % m) * k + q / m]).collect()
                        } else {
                            a.clone()
                        };
                        let b_store: Vec<f32> = if tb {
                            (0..n * k).map(|q| b[(q % k) * n + q / k]).collect()
                        } else {
                            b.clone()
                        };
                        let av = if ta {
                            MatRef::new(&a_store, k, m).t()
                        } else {
                            MatRef::new(&a_store, m, k)
                        };
                        let bv = if tb {
                            MatRef::new(&b_store, n, k).t()
                        } else {
                            MatRef::new(&b_store, k, n)
                        };
                        let mut c = vec![0.5f32; m * n];
                        matmul(MatMut::new(&mut c, m, n), av, bv, acc);
                        let want = naive(&a, &b, m, k, n);
                        for (x, w) in c.iter().zip(&want) {
                            let w = if acc { w + 0.5 } else { *w };
                            if (x - w).abs() > 1e-4 * (1.0 + w.abs()) {
                                failures.push((m, k, n, ta, tb, acc));
                                break;
                            }
                        }
                    }
                }
            }
        }
        assert!(failures.is_empty(), "{failures:?}");
    }

    #[test]
    #[should_panic(expected = "exceeds")]
    fn rejects_views_outside_the_slice() {
        let a = [0.0f32; 5];
        let _ = MatRef::new(&a, 2, 3);
    }
}
