//! Matrix product `a (m x k) * b (k x n)`.

use crate::graph::{Backprop, Graph, Var};
use crate::matmul::{Operand, matmul};
use crate::ops::Op;
use crate::{Scalar, Tensor};

impl<T: Scalar> Graph<'_, T> {
    /// `a * b`.
    ///
    /// # Panics
    /// If `a.cols() != b.rows()`.
    pub fn matmul(&mut self, a: Var, b: Var) -> Var {
        let (av, bv) = (self.value(a), self.value(b));
        assert_eq!(av.cols(), bv.rows(), "matmul: {:?} * {:?}", av.shape(), bv.shape());
        let mut out = Tensor::zeros(av.rows(), bv.cols());
        matmul(&mut out, Operand::Plain(av), Operand::Plain(bv), false);
        self.push(out, Op::MatMul(a, b))
    }
}

/// `da += g * b^T`, `db += a^T * g`.
pub(super) fn backward<T: Scalar>(a: Var, b: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let (av, bv) = (bp.value(a), bp.value(b));
    if bp.wants(a) {
        matmul(bp.slot(a), Operand::Plain(g), Operand::Transposed(bv), true);
    }
    if bp.wants(b) {
        matmul(bp.slot(b), Operand::Transposed(av), Operand::Plain(g), true);
    }
}
