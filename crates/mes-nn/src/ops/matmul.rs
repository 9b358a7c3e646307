//! Matrix product `a (m x k) * b (k x n)`.

use crate::graph::{Backprop, Graph, Var};
use crate::matmul::{Keep, Operand, linear, matmul};
use crate::ops::Op;
use crate::{Scalar, Tensor};

impl<T: Scalar> Graph<'_, T> {
    /// `a * b`.
    ///
    /// # Panics
    /// If `a.cols() != b.rows()`.
    pub fn matmul(&mut self, a: Var, b: Var) -> Var {
        let (sa, sb) = (self.value(a).shape(), self.value(b).shape());
        assert_eq!(sa.1, sb.0, "matmul: {sa:?} * {sb:?}");
        let mut out = self.alloc(sa.0, sb.1);
        let keep = self.keep(b);
        matmul(&mut out, Operand::Plain(self.value(a)), Operand::Plain(self.value(b)), false, self.precision(), keep);
        self.push(out, Op::MatMul(a, b))
    }
}

impl<T: Scalar> Graph<'_, T> {
    /// `x W + b` with the bias row `b` (`1 x n`) broadcast: one op instead of
    /// a product and an add, so the output is written once (bias copied in,
    /// product accumulated onto it).
    ///
    /// # Panics
    /// If the shapes do not fit.
    pub fn linear(&mut self, x: Var, w: Var, b: Var) -> Var {
        self.linear_op(x, w, b, false)
    }

    /// `relu(x W + b)` as one op: the same values and gradients, bit for
    /// bit, as [`Graph::linear`] then [`Graph::relu`], without the ReLU's
    /// own pass over the output in bf16 (the product applies it to each
    /// output block while the block is in L1) and with one node fewer.
    ///
    /// # Panics
    /// If the shapes do not fit.
    pub fn linear_relu(&mut self, x: Var, w: Var, b: Var) -> Var {
        self.linear_op(x, w, b, true)
    }

    fn linear_op(&mut self, x: Var, w: Var, b: Var, relu: bool) -> Var {
        let (sx, sw, sb) = (self.value(x).shape(), self.value(w).shape(), self.value(b).shape());
        assert!(sx.1 == sw.0 && sb == (1, sw.1), "linear: {sx:?} * {sw:?} + {sb:?}");
        let mut out = self.alloc(sx.0, sw.1);
        let (xv, wv) = (Operand::Plain(self.value(x)), Operand::Plain(self.value(w)));
        linear(&mut out, (xv, wv), self.value(b), self.precision(), self.keep(w), relu);
        self.push(out, if relu { Op::LinearRelu(x, w, b) } else { Op::Linear(x, w, b) })
    }
}

/// The gradient at `relu(z)`'s input: `0 + g * (y > 0)`, the bits of the
/// ReLU op's backward into a fresh slot; then [`backward_linear`].
pub(super) fn backward_linear_relu<T: Scalar>(
    (x, w, b): (Var, Var, Var),
    out: &Tensor<T>,
    g: &Tensor<T>,
    bp: &mut Backprop<'_, '_, T>,
) {
    let mut dz = bp.scratch(g.rows(), g.cols());
    for ((d, &gi), &y) in dz.data_mut().iter_mut().zip(g.data()).zip(out.data()) {
        *d = T::ZERO + gi * if y > T::ZERO { T::ONE } else { T::ZERO };
    }
    backward_linear(x, w, b, &dz, bp);
    bp.recycle(dz);
}

/// `dx += g W^T`, `dW += x^T g`, `db += sum over rows of g`.
pub(super) fn backward_linear<T: Scalar>(x: Var, w: Var, b: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    backward(x, w, g, bp);
    if bp.wants(b) {
        let db = bp.slot(b).data_mut();
        for r in 0..g.rows() {
            for (d, &gi) in db.iter_mut().zip(g.row(r)) {
                *d += gi;
            }
        }
    }
}

/// `da += g * b^T`, `db += a^T * g`.
pub(super) fn backward<T: Scalar>(a: Var, b: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let (av, bv, precision) = (bp.value(a), bp.value(b), bp.precision());
    if bp.wants(a) {
        let keep = bp.keep(b);
        let (slot, fresh) = bp.slot_or_fresh(a);
        matmul(slot, Operand::Plain(g), Operand::Transposed(bv), !fresh, precision, keep);
    }
    if bp.wants(b) {
        let (slot, fresh) = bp.slot_or_fresh(b);
        matmul(slot, Operand::Transposed(av), Operand::Plain(g), !fresh, precision, Keep::No);
    }
}
