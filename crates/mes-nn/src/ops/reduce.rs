//! Sums and means, over everything (`1 x 1`) or over each row (`B x 1`).

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ReduceKind {
    SumAll,
    MeanAll,
    SumRows,
    MeanRows,
}

impl<T: Scalar> Graph<'_, T> {
    fn reduce(&mut self, kind: ReduceKind, a: Var) -> Var {
        let rows = self.value(a).rows();
        let mut out = self.alloc(if matches!(kind, ReduceKind::SumAll | ReduceKind::MeanAll) { 1 } else { rows }, 1);
        let x = self.value(a);
        let row_sum = |r: usize| x.row(r).iter().fold(T::ZERO, |s, &v| s + v);
        let n = T::from_f64(x.len() as f64);
        let width = T::from_f64(x.cols() as f64);
        let total = || (0..rows).fold(T::ZERO, |s, r| s + row_sum(r));
        match kind {
            ReduceKind::SumAll => out.data_mut()[0] = total(),
            ReduceKind::MeanAll => out.data_mut()[0] = total() / n,
            ReduceKind::SumRows => out.data_mut().iter_mut().enumerate().for_each(|(r, o)| *o = row_sum(r)),
            ReduceKind::MeanRows => out.data_mut().iter_mut().enumerate().for_each(|(r, o)| *o = row_sum(r) / width),
        }
        self.push(out, Op::Reduce(kind, a))
    }

    /// Sum of all elements, `1 x 1`.
    pub fn sum(&mut self, a: Var) -> Var {
        self.reduce(ReduceKind::SumAll, a)
    }

    /// Mean of all elements, `1 x 1`.
    pub fn mean(&mut self, a: Var) -> Var {
        self.reduce(ReduceKind::MeanAll, a)
    }

    /// Sum of each row, `B x 1`.
    pub fn sum_rows(&mut self, a: Var) -> Var {
        self.reduce(ReduceKind::SumRows, a)
    }

    /// Mean of each row, `B x 1`.
    pub fn mean_rows(&mut self, a: Var) -> Var {
        self.reduce(ReduceKind::MeanRows, a)
    }
}

pub(super) fn backward<T: Scalar>(kind: ReduceKind, a: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(a) {
        return;
    }
    let slot = bp.slot(a);
    let (rows, cols) = slot.shape();
    let n = T::from_f64((rows * cols) as f64);
    let width = T::from_f64(cols as f64);
    for r in 0..rows {
        let d = match kind {
            ReduceKind::SumAll => g.item(),
            ReduceKind::MeanAll => g.item() / n,
            ReduceKind::SumRows => g.get(r, 0),
            ReduceKind::MeanRows => g.get(r, 0) / width,
        };
        for s in slot.row_mut(r) {
            *s += d;
        }
    }
}
