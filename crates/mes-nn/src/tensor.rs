//! A 2-D row-major tensor: rows are the batch, columns the features.

use crate::bf16::PackCache;
use crate::{NnError, Scalar};

/// A dense row-major matrix of `rows x cols` elements.
///
/// Invariant: `data.len() == rows * cols`, and `packs` holds only packs
/// of the current elements (every `&mut` access to them invalidates it).
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor<T = f32> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
    /// The bf16 tile forms of this tensor as a product's right operand,
    /// kept while it does not change (a weight between optimiser steps).
    packs: PackCache,
}

impl<T: Scalar> Tensor<T> {
    /// A tensor of zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self { rows, cols, data: vec![T::ZERO; rows * cols], packs: PackCache::default() }
    }

    /// A tensor filled with `value`.
    pub fn full(rows: usize, cols: usize, value: T) -> Self {
        Self { rows, cols, data: vec![value; rows * cols], packs: PackCache::default() }
    }

    /// Wraps row-major `data`; fails if its length is not `rows * cols`.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<T>) -> Result<Self, NnError> {
        if data.len() != rows * cols {
            return Err(NnError::Shape(format!("Tensor::from_vec: {} elements cannot fill {rows}x{cols}", data.len())));
        }
        Ok(Self { rows, cols, data, packs: PackCache::default() })
    }

    /// Builds a tensor element by element from `f(row, col)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                data.push(f(r, c));
            }
        }
        Self { rows, cols, data, packs: PackCache::default() }
    }

    /// A `1 x n` tensor holding `values`.
    pub fn row_vector(values: &[T]) -> Self {
        Self { rows: 1, cols: values.len(), data: values.to_vec(), packs: PackCache::default() }
    }

    /// A `1 x 1` tensor.
    pub fn scalar(value: T) -> Self {
        Self { rows: 1, cols: 1, data: vec![value], packs: PackCache::default() }
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    /// `(rows, cols)`.
    pub fn shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    pub fn data(&self) -> &[T] {
        &self.data
    }

    /// The elements, to change (drops the packs kept of the old ones).
    pub fn data_mut(&mut self) -> &mut [T] {
        self.packs.invalidate();
        &mut self.data
    }

    /// The kept bf16 packs of this tensor.
    pub(crate) fn packs(&self) -> &PackCache {
        &self.packs
    }

    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Row `r` as a slice.
    pub fn row(&self, r: usize) -> &[T] {
        &self.data[r * self.cols..(r + 1) * self.cols]
    }

    pub fn row_mut(&mut self, r: usize) -> &mut [T] {
        self.packs.invalidate();
        &mut self.data[r * self.cols..(r + 1) * self.cols]
    }

    pub fn get(&self, r: usize, c: usize) -> T {
        self.data[r * self.cols + c]
    }

    pub fn set(&mut self, r: usize, c: usize, value: T) {
        self.packs.invalidate();
        self.data[r * self.cols + c] = value;
    }

    /// The single element of a `1 x 1` tensor.
    ///
    /// # Panics
    /// If the tensor is not `1 x 1` (a programming error, not bad input).
    pub fn item(&self) -> T {
        assert_eq!(self.shape(), (1, 1), "Tensor::item on a {}x{} tensor", self.rows, self.cols);
        self.data[0]
    }

    /// Applies `f` to every element.
    pub fn map(&self, f: impl Fn(T) -> T) -> Self {
        Self {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|&x| f(x)).collect(),
            packs: PackCache::default(),
        }
    }

    /// Converts the element type (e.g. f32 weights to f64 for gradient checks).
    pub fn cast<U: Scalar>(&self) -> Tensor<U> {
        Tensor {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|x| U::from_f64(x.to_f64())).collect(),
            packs: PackCache::default(),
        }
    }

    /// True when no element is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.data.iter().all(|x| x.is_finite())
    }

    /// Largest absolute element-wise difference; `f64::INFINITY` on a shape mismatch.
    pub fn max_abs_diff(&self, other: &Self) -> f64 {
        if self.shape() != other.shape() {
            return f64::INFINITY;
        }
        self.data.iter().zip(&other.data).map(|(a, b)| (a.to_f64() - b.to_f64()).abs()).fold(0.0, f64::max)
    }

    /// Sum of squares of all elements, accumulated in f64.
    pub fn sum_squares(&self) -> f64 {
        sum_squares_of(&self.data)
    }

    /// `self * other` (matrix product), allocating the result, in this
    /// thread's [`crate::precision`].
    pub fn matmul(&self, other: &Self) -> Self {
        let mut out = Self::zeros(self.rows, other.cols);
        self.matmul_into(other, &mut out);
        out
    }

    /// `out = self * other` in this thread's [`crate::precision`].
    ///
    /// # Panics
    /// If the shapes do not fit.
    pub fn matmul_into(&self, other: &Self, out: &mut Self) {
        crate::matmul::matmul(
            out,
            crate::matmul::Operand::Plain(self),
            crate::matmul::Operand::Plain(other),
            false,
            crate::precision(),
            crate::matmul::Keep::No,
        );
    }
}

/// [`Tensor::sum_squares`]: eight running sums, so the loop is not one
/// long dependency chain of f64 additions (4 cycles each) and vectorises;
/// compiled for AVX-512 and AVX2 too (the same operations in the same
/// order at any width, so the same bits; it is the gradient norm of every
/// Adam step).
#[multiversion::multiversion(targets("x86_64+avx512f+avx512vl+fma", "x86_64+avx2+fma"))]
fn sum_squares_of<T: Scalar>(data: &[T]) -> f64 {
    let mut acc = [0.0f64; 8];
    let chunks = data.chunks_exact(8);
    let tail: f64 = chunks.remainder().iter().map(|x| x.to_f64() * x.to_f64()).sum();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x.to_f64() * x.to_f64();
        }
    }
    acc.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vectorised clones sum in the order written out here, bit for bit
    /// (lengths around the 8-wide chunks and the tail).
    #[test]
    fn sum_squares_keeps_the_order_of_its_eight_sums() {
        for len in [0, 1, 7, 8, 9, 63, 1000, 65_541] {
            let t = Tensor::from_fn(1, len, |_, c| ((c as f32) * 0.731).sin() * (1.0 + c as f32 * 1e-3));
            let mut acc = [0.0f64; 8];
            let whole = len / 8 * 8;
            for (i, &x) in t.data()[..whole].iter().enumerate() {
                acc[i % 8] += f64::from(x) * f64::from(x);
            }
            let tail: f64 = t.data()[whole..].iter().map(|&x| f64::from(x) * f64::from(x)).sum();
            let want = acc.iter().sum::<f64>() + tail;
            assert_eq!(t.sum_squares().to_bits(), want.to_bits(), "length {len}");
        }
    }
}
