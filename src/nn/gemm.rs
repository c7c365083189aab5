//! Dense matrix products behind a small interface, so another backend (a GPU one) can be added later.
//!
//! [`Gemm`] is the interface the layers use: `C = op(A)·op(B)` or `C += op(A)·op(B)`, with the three forms a
//! hand-written backward needs (`A·B` forward, `Aᵀ·B` weight gradients, `A·Bᵀ` input gradients). Every call is
//! single-threaded: callers parallelise over row chunks. [`CpuGemm`] implements it with one of two crates: `gemm`
//! (built with its `x86-v4` AVX-512 kernels) is the faster one where the CPU has AVX-512, `matrixmultiply` is faster
//! everywhere else (measured on this project's layer shapes: `cargo bench --bench nn`); [`CpuGemm::detect`] picks
//! by CPU.

use super::matrix::{MatMut, MatRef};

/// Whether an operand enters a product as it is or transposed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transpose {
    No,
    Yes,
}

/// Single-threaded general matrix multiplication.
pub trait Gemm: Sync {
    /// `c = op(a)·op(b)`, or `c += op(a)·op(b)` when `accumulate`. Panics on mismatched shapes.
    fn gemm(&self, a: MatRef<'_>, ta: Transpose, b: MatRef<'_>, tb: Transpose, c: MatMut<'_>, accumulate: bool);

    /// `c = a·b` (or `c += a·b`): the forward product.
    fn matmul(&self, a: MatRef<'_>, b: MatRef<'_>, c: MatMut<'_>, accumulate: bool) {
        self.gemm(a, Transpose::No, b, Transpose::No, c, accumulate);
    }

    /// `c += aᵀ·b` (or `c = aᵀ·b`): weight gradients from inputs `a` and output gradients `b`.
    fn matmul_tn(&self, a: MatRef<'_>, b: MatRef<'_>, c: MatMut<'_>, accumulate: bool) {
        self.gemm(a, Transpose::Yes, b, Transpose::No, c, accumulate);
    }

    /// `c = a·bᵀ` (or `c += a·bᵀ`): input gradients from output gradients `a` and weights `b`.
    fn matmul_nt(&self, a: MatRef<'_>, b: MatRef<'_>, c: MatMut<'_>, accumulate: bool) {
        self.gemm(a, Transpose::No, b, Transpose::Yes, c, accumulate);
    }
}

/// The CPU kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CpuGemm {
    /// The `gemm` crate (with AVX-512 kernels when the CPU has them).
    Gemm,
    /// The `matrixmultiply` crate (AVX2/FMA kernels).
    MatrixMultiply,
}

impl CpuGemm {
    /// The faster kernel for this CPU: `gemm` where AVX-512 is available, `matrixmultiply` otherwise.
    pub fn detect() -> Self {
        if has_avx512() {
            CpuGemm::Gemm
        } else {
            CpuGemm::MatrixMultiply
        }
    }
}

impl Default for CpuGemm {
    fn default() -> Self {
        Self::detect()
    }
}

#[cfg(target_arch = "x86_64")]
fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl")
}

#[cfg(not(target_arch = "x86_64"))]
fn has_avx512() -> bool {
    false
}

/// A matrix operand as the kernels see it: a base pointer with row and column strides.
struct Strided {
    ptr: *const f32,
    rows: usize,
    cols: usize,
    row_stride: isize,
    col_stride: isize,
}

impl Strided {
    fn new(m: MatRef<'_>, transpose: Transpose) -> Self {
        let (rows, cols, stride) = (m.rows(), m.cols(), m.cols() as isize);
        let ptr = m.as_slice().as_ptr();
        match transpose {
            Transpose::No => Self { ptr, rows, cols, row_stride: stride, col_stride: 1 },
            Transpose::Yes => Self { ptr, rows: cols, cols: rows, row_stride: 1, col_stride: stride },
        }
    }
}

impl Gemm for CpuGemm {
    fn gemm(&self, a: MatRef<'_>, ta: Transpose, b: MatRef<'_>, tb: Transpose, mut c: MatMut<'_>, accumulate: bool) {
        let (a, b) = (Strided::new(a, ta), Strided::new(b, tb));
        assert_eq!(a.cols, b.rows, "gemm: inner dimensions differ ({}×{} · {}×{})", a.rows, a.cols, b.rows, b.cols);
        assert_eq!((c.rows(), c.cols()), (a.rows, b.cols), "gemm: output shape does not match the product");
        let (m, k, n) = (a.rows, a.cols, b.cols);
        if m == 0 || n == 0 {
            return;
        }
        if k == 0 {
            if !accumulate {
                c.fill(0.0);
            }
            return;
        }
        let c_ptr = c.as_mut_slice().as_mut_ptr();
        let c_stride = n as isize;
        // SAFETY: `Strided::new` derives every stride from a `MatRef` whose slice holds exactly rows × cols values, so
        // each kernel touches only elements inside `a`, `b` and `c`; `c` is borrowed mutably, so it cannot alias them.
        unsafe {
            match self {
                CpuGemm::Gemm => ::gemm::gemm(
                    m,
                    n,
                    k,
                    c_ptr,
                    1,
                    c_stride,
                    accumulate,
                    a.ptr,
                    a.col_stride,
                    a.row_stride,
                    b.ptr,
                    b.col_stride,
                    b.row_stride,
                    1.0,
                    1.0,
                    false,
                    false,
                    false,
                    ::gemm::Parallelism::None,
                ),
                CpuGemm::MatrixMultiply => matrixmultiply::sgemm(
                    m,
                    k,
                    n,
                    1.0,
                    a.ptr,
                    a.row_stride,
                    a.col_stride,
                    b.ptr,
                    b.row_stride,
                    b.col_stride,
                    if accumulate { 1.0 } else { 0.0 },
                    c_ptr,
                    c_stride,
                    1,
                ),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::matrix::Matrix;

    fn naive(a: &Matrix, ta: Transpose, b: &Matrix, tb: Transpose) -> Matrix {
        let at = |i: usize, j: usize| if ta == Transpose::No { a.get(i, j) } else { a.get(j, i) };
        let bt = |i: usize, j: usize| if tb == Transpose::No { b.get(i, j) } else { b.get(j, i) };
        let (m, k) = if ta == Transpose::No { (a.rows(), a.cols()) } else { (a.cols(), a.rows()) };
        let n = if tb == Transpose::No { b.cols() } else { b.rows() };
        Matrix::from_fn(m, n, |i, j| (0..k).map(|p| at(i, p) * bt(p, j)).sum())
    }

    fn pattern(rows: usize, cols: usize, seed: usize) -> Matrix {
        Matrix::from_fn(rows, cols, |i, j| (((i * 31 + j * 17 + seed * 7) % 23) as f32 - 11.0) / 8.0)
    }

    #[test]
    fn every_form_matches_the_naive_product_on_both_kernels() {
        let (m, k, n) = (37, 19, 23);
        for kernel in [CpuGemm::Gemm, CpuGemm::MatrixMultiply] {
            for (ta, tb) in
                [(Transpose::No, Transpose::No), (Transpose::Yes, Transpose::No), (Transpose::No, Transpose::Yes)]
            {
                let a = if ta == Transpose::No { pattern(m, k, 1) } else { pattern(k, m, 1) };
                let b = if tb == Transpose::No { pattern(k, n, 2) } else { pattern(n, k, 2) };
                let expected = naive(&a, ta, &b, tb);
                let mut c = pattern(m, n, 3);
                kernel.gemm(a.view(), ta, b.view(), tb, c.view_mut(), false);
                for (x, y) in c.as_slice().iter().zip(expected.as_slice()) {
                    assert!((x - y).abs() < 1e-4, "{kernel:?} {ta:?} {tb:?}: {x} vs {y}");
                }
                let initial = pattern(m, n, 3);
                let mut c = initial.clone();
                kernel.gemm(a.view(), ta, b.view(), tb, c.view_mut(), true);
                for ((x, y), c0) in c.as_slice().iter().zip(expected.as_slice()).zip(initial.as_slice()) {
                    assert!((x - (y + c0)).abs() < 1e-4, "{kernel:?} {ta:?} {tb:?} accumulate: {x} vs {}", y + c0);
                }
            }
        }
    }

    #[test]
    fn empty_inner_dimension_clears_or_keeps_the_output() {
        let (a, b) = (Matrix::zeros(3, 0), Matrix::zeros(0, 2));
        let mut c = pattern(3, 2, 0);
        CpuGemm::Gemm.matmul(a.view(), b.view(), c.view_mut(), true);
        assert_eq!(c, pattern(3, 2, 0));
        CpuGemm::MatrixMultiply.matmul(a.view(), b.view(), c.view_mut(), false);
        assert!(c.as_slice().iter().all(|&x| x == 0.0));
    }

    #[test]
    #[should_panic(expected = "inner dimensions differ")]
    fn mismatched_shapes_panic() {
        let (a, b) = (Matrix::zeros(2, 3), Matrix::zeros(2, 3));
        let mut c = Matrix::zeros(2, 3);
        CpuGemm::Gemm.matmul(a.view(), b.view(), c.view_mut(), false);
    }
}
