//! `mix`: the per-sample weighted sum of K same-shape tensors, the blend of
//! eq. 15 (MELA, on pre-activations) and eq. 17 (MoE, on actions).

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

/// `out[b, :] = sum_k w[b, k] * x_k[b, :]` (overwrites `out`).
pub(crate) fn mix_into<T: Scalar>(w: &Tensor<T>, xs: &[&Tensor<T>], out: &mut Tensor<T>) {
    for r in 0..out.rows() {
        let wr = w.row(r);
        let o = out.row_mut(r);
        for (oi, &xi) in o.iter_mut().zip(xs[0].row(r)) {
            *oi = wr[0] * xi;
        }
        for (k, x) in xs.iter().enumerate().skip(1) {
            let wk = wr[k];
            for (oi, &xi) in o.iter_mut().zip(x.row(r)) {
                *oi += wk * xi;
            }
        }
    }
}

impl<T: Scalar> Graph<'_, T> {
    /// `y[b, :] = sum_k weights[b, k] * xs[k][b, :]` with `weights` of `B x K`.
    ///
    /// # Panics
    /// If `weights` is not `B x xs.len()` or the `xs` differ in shape.
    pub fn mix(&mut self, weights: Var, xs: &[Var]) -> Var {
        let shape = self.value(xs[0]).shape();
        let mut out = self.alloc(shape.0, shape.1);
        let w = self.value(weights);
        assert_eq!(
            w.shape(),
            (shape.0, xs.len()),
            "mix: weights {:?} for {} tensors of {shape:?}",
            w.shape(),
            xs.len()
        );
        let values: Vec<&Tensor<T>> = xs.iter().map(|&v| self.value(v)).collect();
        for x in &values {
            assert_eq!(x.shape(), shape, "mix: tensors of {shape:?} and {:?}", x.shape());
        }
        mix_into(w, &values, &mut out);
        self.push(out, Op::Mix(weights, xs.to_vec()))
    }
}

/// `dx_k[b, :] = w[b, k] g[b, :]`; `dw[b, k] = <g[b, :], x_k[b, :]>`.
pub(super) fn backward<T: Scalar>(weights: Var, xs: &[Var], g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let w = bp.value(weights);
    for (k, &x) in xs.iter().enumerate() {
        if !bp.wants(x) {
            continue;
        }
        let slot = bp.slot(x);
        for r in 0..g.rows() {
            let wk = w.get(r, k);
            for (s, &gi) in slot.row_mut(r).iter_mut().zip(g.row(r)) {
                *s += wk * gi;
            }
        }
    }
    if bp.wants(weights) {
        let values: Vec<&Tensor<T>> = xs.iter().map(|&v| bp.value(v)).collect();
        let slot = bp.slot(weights);
        for r in 0..g.rows() {
            for (k, x) in values.iter().enumerate() {
                let dot = g.row(r).iter().zip(x.row(r)).fold(T::ZERO, |s, (&gi, &xi)| s + gi * xi);
                slot.data_mut()[r * xs.len() + k] += dot;
            }
        }
    }
}
