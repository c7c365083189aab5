//! Row-major `f32` matrices: one row per point, one column per feature.
//!
//! [`Matrix`] owns its storage; [`MatRef`] and [`MatMut`] borrow a contiguous row-major block (a whole matrix, a
//! range of its rows, or a parameter range of the flat store). The row stride is always the column count, so a range
//! of rows is a plain sub-slice: that is what lets the layers split work into row chunks without copying.

use std::ops::Range;

/// An owned row-major matrix.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f32>,
}

/// `rows × cols`, refusing a product that overflows: a wrapped size could match a short slice, and the GEMM
/// kernels derive their strides from the shape.
fn element_count(rows: usize, cols: usize) -> usize {
    rows.checked_mul(cols).unwrap_or_else(|| panic!("a {rows}×{cols} matrix has more elements than usize holds"))
}

impl Matrix {
    /// A `rows × cols` matrix of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self { rows, cols, data: vec![0.0; element_count(rows, cols)] }
    }

    /// Wraps row-major `data`; panics unless it holds exactly `rows × cols` values.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f32>) -> Self {
        assert_eq!(data.len(), element_count(rows, cols), "matrix data length does not match {rows}×{cols}");
        Self { rows, cols, data }
    }

    /// A matrix whose entry `(i, j)` is `f(i, j)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let data = (0..element_count(rows, cols)).map(|index| f(index / cols, index % cols)).collect();
        Self { rows, cols, data }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.data
    }

    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn row_mut(&mut self, i: usize) -> &mut [f32] {
        &mut self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.cols + j]
    }

    /// Changes the shape, reusing the allocation when it is large enough; the contents are unspecified afterwards.
    pub fn resize(&mut self, rows: usize, cols: usize) {
        self.rows = rows;
        self.cols = cols;
        self.data.resize(element_count(rows, cols), 0.0);
    }

    pub fn view(&self) -> MatRef<'_> {
        MatRef { rows: self.rows, cols: self.cols, data: &self.data }
    }

    pub fn view_mut(&mut self) -> MatMut<'_> {
        MatMut { rows: self.rows, cols: self.cols, data: &mut self.data }
    }
}

/// A borrowed, read-only row-major matrix.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    rows: usize,
    cols: usize,
    data: &'a [f32],
}

impl<'a> MatRef<'a> {
    /// Views `data` as a `rows × cols` matrix; panics unless it holds exactly `rows × cols` values.
    pub fn new(rows: usize, cols: usize, data: &'a [f32]) -> Self {
        assert_eq!(data.len(), element_count(rows, cols), "matrix data length does not match {rows}×{cols}");
        Self { rows, cols, data }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn as_slice(&self) -> &'a [f32] {
        self.data
    }

    pub fn row(&self, i: usize) -> &'a [f32] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.data[i * self.cols + j]
    }

    /// The rows in `rows`, as a matrix of their own.
    pub fn row_range(&self, rows: Range<usize>) -> MatRef<'a> {
        MatRef::new(rows.len(), self.cols, &self.data[rows.start * self.cols..rows.end * self.cols])
    }
}

/// A borrowed, writable row-major matrix.
#[derive(Debug)]
pub struct MatMut<'a> {
    rows: usize,
    cols: usize,
    data: &'a mut [f32],
}

impl<'a> MatMut<'a> {
    /// Views `data` as a `rows × cols` matrix; panics unless it holds exactly `rows × cols` values.
    pub fn new(rows: usize, cols: usize, data: &'a mut [f32]) -> Self {
        assert_eq!(data.len(), element_count(rows, cols), "matrix data length does not match {rows}×{cols}");
        Self { rows, cols, data }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn as_slice(&self) -> &[f32] {
        self.data
    }

    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        self.data
    }

    /// Gives the borrowed storage back, for the full lifetime `'a`.
    pub fn into_slice(self) -> &'a mut [f32] {
        self.data
    }

    pub fn row_mut(&mut self, i: usize) -> &mut [f32] {
        &mut self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// A read-only view of the same matrix.
    pub fn as_ref(&self) -> MatRef<'_> {
        MatRef { rows: self.rows, cols: self.cols, data: self.data }
    }

    /// A shorter-lived writable view of the same matrix, leaving `self` usable afterwards.
    pub fn reborrow(&mut self) -> MatMut<'_> {
        MatMut { rows: self.rows, cols: self.cols, data: self.data }
    }

    pub fn fill(&mut self, value: f32) {
        self.data.fill(value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_share_row_major_layout() {
        let m = Matrix::from_fn(3, 2, |i, j| (10 * i + j) as f32);
        assert_eq!(m.as_slice(), &[0.0, 1.0, 10.0, 11.0, 20.0, 21.0]);
        assert_eq!(m.view().row(2), &[20.0, 21.0]);
        let tail = m.view().row_range(1..3);
        assert_eq!((tail.rows(), tail.cols()), (2, 2));
        assert_eq!(tail.get(0, 1), 11.0);
    }

    #[test]
    fn resize_keeps_allocation_when_shrinking() {
        let mut m = Matrix::zeros(8, 4);
        let capacity = m.data.capacity();
        m.resize(2, 3);
        assert_eq!(m.as_slice().len(), 6);
        assert_eq!(m.data.capacity(), capacity);
    }

    #[test]
    #[should_panic(expected = "does not match")]
    fn wrong_length_is_rejected() {
        let _ = MatRef::new(2, 2, &[0.0; 3]);
    }

    #[test]
    #[should_panic(expected = "more elements than usize holds")]
    fn a_shape_whose_size_wraps_is_rejected() {
        // (2^63 + 1) × 2 wraps to 2: without the check it would view a 2-element slice as a huge matrix.
        let _ = MatRef::new((1 << 63) + 1, 2, &[0.0; 2]);
    }
}
