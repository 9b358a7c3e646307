//! The differentiable operations: each file adds ops to [`Graph`] and holds
//! their backward rules. Shape mismatches are programming errors and panic
//! with both shapes; data (observations, files) is validated at the edges.

pub mod batch_renorm;
mod binary;
mod columns;
mod matmul;
pub(crate) mod mix;
pub mod norm;
mod reduce;
pub(crate) mod softmax;
mod squash;
mod unary;

#[cfg(test)]
pub(crate) mod gradcheck;

use crate::graph::{Backprop, Var};
use crate::{Scalar, Tensor};

/// One recorded operation and its inputs.
#[derive(Debug)]
pub(crate) enum Op<T> {
    Leaf,
    MatMul(Var, Var),
    Linear(Var, Var, Var),
    LinearRelu(Var, Var, Var),
    LayerNorm(Var, Var, Var),
    /// `(x, gain, offset)` and what the forward normalised with.
    BatchRenorm(Var, Var, Var, Box<batch_renorm::RenormCache<T>>),
    Binary(binary::BinaryKind, Var, Var),
    Min(Var, Var),
    Unary(unary::UnaryKind<T>, Var),
    Softmax(Var),
    LogSoftmax(Var),
    Reduce(reduce::ReduceKind, Var),
    Concat(Vec<Var>),
    Slice(Var, usize),
    Gather(Var, Vec<usize>),
    Mix(Var, Vec<Var>),
    Squash(Var),
    /// `(u, action)`: `action` is the `Squash` node of `u`, read by the backward.
    SquashLogDet(Var, Var),
}

impl<T: Scalar> Op<T> {
    pub(crate) fn for_each_input(&self, mut f: impl FnMut(Var)) {
        match self {
            Op::Leaf => {}
            Op::MatMul(a, b) | Op::Binary(_, a, b) | Op::Min(a, b) => {
                f(*a);
                f(*b);
            }
            Op::Linear(x, w, b) | Op::LinearRelu(x, w, b) | Op::LayerNorm(x, w, b) | Op::BatchRenorm(x, w, b, _) => {
                f(*x);
                f(*w);
                f(*b);
            }
            Op::Unary(_, a)
            | Op::Softmax(a)
            | Op::LogSoftmax(a)
            | Op::Reduce(_, a)
            | Op::Slice(a, _)
            | Op::Gather(a, _)
            | Op::Squash(a)
            | Op::SquashLogDet(a, _) => f(*a),
            Op::Concat(xs) => xs.iter().copied().for_each(f),
            Op::Mix(w, xs) => {
                f(*w);
                xs.iter().copied().for_each(f);
            }
        }
    }

    /// Adds this op's contribution to its inputs' gradients, given the
    /// op's output `out` and the gradient `g` of the loss with respect to it.
    pub(crate) fn backward(&self, out: &Tensor<T>, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
        match self {
            Op::Leaf => {}
            Op::MatMul(a, b) => matmul::backward(*a, *b, g, bp),
            Op::Linear(x, w, b) => matmul::backward_linear(*x, *w, *b, g, bp),
            Op::LinearRelu(x, w, b) => matmul::backward_linear_relu((*x, *w, *b), out, g, bp),
            Op::LayerNorm(x, gain, offset) => norm::backward((*x, *gain, *offset), g, bp),
            Op::BatchRenorm(x, gain, offset, c) => batch_renorm::backward((*x, *gain, *offset), c, g, bp),
            Op::Binary(kind, a, b) => binary::backward(*kind, *a, *b, g, bp),
            Op::Min(a, b) => binary::backward_min(*a, *b, g, bp),
            Op::Unary(kind, a) => unary::backward(kind, *a, out, g, bp),
            Op::Softmax(a) => softmax::backward_softmax(*a, out, g, bp),
            Op::LogSoftmax(a) => softmax::backward_log_softmax(*a, out, g, bp),
            Op::Reduce(kind, a) => reduce::backward(*kind, *a, g, bp),
            Op::Concat(xs) => columns::backward_concat(xs, g, bp),
            Op::Slice(a, start) => columns::backward_slice(*a, *start, g, bp),
            Op::Gather(a, idx) => columns::backward_gather(*a, idx, g, bp),
            Op::Mix(w, xs) => mix::backward(*w, xs, g, bp),
            Op::Squash(u) => squash::backward_tanh(*u, out, g, bp),
            Op::SquashLogDet(u, action) => squash::backward_log_det(*u, *action, g, bp),
        }
    }
}
