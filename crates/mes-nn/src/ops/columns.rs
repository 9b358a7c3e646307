//! Column plumbing: concatenation, slicing and gathering by an index list
//! (how each network reads its own state variables out of the observation).

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

impl<T: Scalar> Graph<'_, T> {
    /// Side-by-side concatenation of tensors with the same number of rows.
    pub fn concat(&mut self, xs: &[Var]) -> Var {
        assert!(!xs.is_empty(), "concat of nothing");
        let rows = self.value(xs[0]).rows();
        let cols: usize = xs.iter().map(|&v| self.value(v).cols()).sum();
        let mut out = self.alloc(rows, cols);
        for r in 0..rows {
            let mut c0 = 0;
            for &v in xs {
                let x = self.value(v);
                assert_eq!(x.rows(), rows, "concat: {rows} rows vs {:?}", x.shape());
                out.row_mut(r)[c0..c0 + x.cols()].copy_from_slice(x.row(r));
                c0 += x.cols();
            }
        }
        self.push(out, Op::Concat(xs.to_vec()))
    }

    /// Columns `start..end`.
    pub fn slice_cols(&mut self, a: Var, start: usize, end: usize) -> Var {
        let (rows, cols) = self.value(a).shape();
        assert!(start <= end && end <= cols, "slice_cols {start}..{end} of {rows}x{cols}");
        let mut out = self.alloc(rows, end - start);
        for r in 0..rows {
            out.row_mut(r).copy_from_slice(&self.value(a).row(r)[start..end]);
        }
        self.push(out, Op::Slice(a, start))
    }

    /// Columns `indices[0], indices[1], ...` (repeats allowed).
    pub fn gather_cols(&mut self, a: Var, indices: &[usize]) -> Var {
        let (rows, cols) = self.value(a).shape();
        if let Some(&bad) = indices.iter().find(|&&i| i >= cols) {
            panic!("gather_cols: index {bad} out of {cols} columns");
        }
        let mut out = self.alloc(rows, indices.len());
        let x = self.value(a);
        for r in 0..rows {
            let src = x.row(r);
            for (o, &i) in out.row_mut(r).iter_mut().zip(indices) {
                *o = src[i];
            }
        }
        self.push(out, Op::Gather(a, indices.to_vec()))
    }
}

pub(super) fn backward_concat<T: Scalar>(xs: &[Var], g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let mut c0 = 0;
    for &v in xs {
        let cols = bp.value(v).cols();
        if bp.wants(v) {
            let slot = bp.slot(v);
            for r in 0..g.rows() {
                for (s, &gi) in slot.row_mut(r).iter_mut().zip(&g.row(r)[c0..c0 + cols]) {
                    *s += gi;
                }
            }
        }
        c0 += cols;
    }
}

pub(super) fn backward_slice<T: Scalar>(a: Var, start: usize, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(a) {
        return;
    }
    let slot = bp.slot(a);
    for r in 0..g.rows() {
        for (s, &gi) in slot.row_mut(r)[start..].iter_mut().zip(g.row(r)) {
            *s += gi;
        }
    }
}

pub(super) fn backward_gather<T: Scalar>(a: Var, indices: &[usize], g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(a) {
        return;
    }
    let slot = bp.slot(a);
    for r in 0..g.rows() {
        let row = slot.row_mut(r);
        for (&i, &gi) in indices.iter().zip(g.row(r)) {
            row[i] += gi;
        }
    }
}
