//! Softmax and log-softmax over each row (the behaviour network's output).

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

/// Writes `log_softmax(x)` of one row into `out`, shifting by the row max so
/// large logits do not overflow.
pub(crate) fn log_softmax_row<T: Scalar>(x: &[T], out: &mut [T]) {
    let max = x.iter().copied().fold(x[0], T::max);
    let mut sum = T::ZERO;
    for &v in x {
        sum += (v - max).exp();
    }
    let log_z = max + sum.ln();
    for (o, &v) in out.iter_mut().zip(x) {
        *o = v - log_z;
    }
}

/// Writes `softmax(x)` of one row into `out`.
pub(crate) fn softmax_row<T: Scalar>(x: &[T], out: &mut [T]) {
    log_softmax_row(x, out);
    for o in out.iter_mut() {
        *o = o.exp();
    }
}

impl<T: Scalar> Graph<'_, T> {
    /// Softmax of each row: non-negative, each row sums to 1.
    pub fn softmax(&mut self, a: Var) -> Var {
        let (rows, cols) = self.value(a).shape();
        let mut out = self.alloc(rows, cols);
        for r in 0..rows {
            softmax_row(self.value(a).row(r), out.row_mut(r));
        }
        self.push(out, Op::Softmax(a))
    }

    /// Log of the softmax of each row, computed stably.
    pub fn log_softmax(&mut self, a: Var) -> Var {
        let (rows, cols) = self.value(a).shape();
        let mut out = self.alloc(rows, cols);
        for r in 0..rows {
            log_softmax_row(self.value(a).row(r), out.row_mut(r));
        }
        self.push(out, Op::LogSoftmax(a))
    }

    /// Mean cross entropy `-(1/B) sum_b sum_i p_bi log softmax(logits)_bi`
    /// of `B x N` logits against target distributions `p` (one-hot labels or
    /// soft targets; a constant): the behaviour network's warm start and the
    /// diversity discriminator's loss (eq. 20).
    pub fn cross_entropy(&mut self, logits: Var, targets: Var) -> Var {
        let rows = self.value(logits).rows().max(1);
        let log_p = self.log_softmax(logits);
        let picked = self.mul(log_p, targets);
        let total = self.sum(picked);
        self.scale(total, T::ZERO - T::ONE / T::from_f64(rows as f64))
    }
}

/// `dx = y * (g - sum(g * y))` per row.
pub(super) fn backward_softmax<T: Scalar>(a: Var, y: &Tensor<T>, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(a) {
        return;
    }
    let slot = bp.slot(a);
    for r in 0..y.rows() {
        let (yr, gr) = (y.row(r), g.row(r));
        let dot = yr.iter().zip(gr).fold(T::ZERO, |s, (&yi, &gi)| s + yi * gi);
        for ((s, &yi), &gi) in slot.row_mut(r).iter_mut().zip(yr).zip(gr) {
            *s += yi * (gi - dot);
        }
    }
}

/// `dx = g - softmax(x) * sum(g)` per row, with `softmax = exp(y)`.
pub(super) fn backward_log_softmax<T: Scalar>(a: Var, y: &Tensor<T>, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(a) {
        return;
    }
    let slot = bp.slot(a);
    for r in 0..y.rows() {
        let (yr, gr) = (y.row(r), g.row(r));
        let total = gr.iter().fold(T::ZERO, |s, &gi| s + gi);
        for ((s, &yi), &gi) in slot.row_mut(r).iter_mut().zip(yr).zip(gr) {
            *s += gi - yi.exp() * total;
        }
    }
}
