//! The tanh squash of SAC's policy, fused: `a = tanh(u)` and each row's
//! `sum_j log(1 - tanh(u_j)^2)` (the change-of-variables term of the
//! log-probability) from one pass over `u`, as two tape nodes instead of
//! the seven element-wise ops (tanh, scale, softplus, add, scale, shift,
//! row sum) that compose it. In f32 the values come from the vectorised
//! approximation of `fastmath.rs` (`Scalar::squash_rows`), so the op is
//! for the bf16 update, which leaves f32 runs their bits; in f64 (the
//! gradient checks) it is exact.

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::ops::unary::accumulate_into;
use crate::{Scalar, Tensor};

impl<T: Scalar> Graph<'_, T> {
    /// `(tanh(u), log_det)`: the squashed `u` (`B x d`) and each row's
    /// `sum_j log(1 - tanh(u_j)^2)` (`B x 1`), computed stably for any `u`.
    pub fn squash(&mut self, u: Var) -> (Var, Var) {
        let (rows, cols) = self.value(u).shape();
        let (mut t, mut ld) = (self.alloc(rows, cols), self.alloc(rows, 1));
        T::squash_rows(self.value(u).data(), t.data_mut(), cols, Some(ld.data_mut()));
        let action = self.push(t, Op::Squash(u));
        let log_det = self.push(ld, Op::SquashLogDet(u, action));
        (action, log_det)
    }

    /// `tanh(u)` as [`Graph::squash`] computes it, without the log term.
    pub fn squash_tanh(&mut self, u: Var) -> Var {
        let (rows, cols) = self.value(u).shape();
        let mut t = self.alloc(rows, cols);
        T::squash_rows(self.value(u).data(), t.data_mut(), cols, None);
        self.push(t, Op::Squash(u))
    }
}

/// `du += g (1 - a^2)` with `a = tanh(u)` the output.
pub(super) fn backward_tanh<T: Scalar>(u: Var, out: &Tensor<T>, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(u) {
        return;
    }
    let x = bp.value(u);
    let (slot, fresh) = bp.slot_or_fresh(u);
    accumulate_into(slot.data_mut(), x.data(), out.data(), g.data(), fresh, |_, y| T::ONE - y * y);
}

/// `du_rj += g_r (-2 a_rj)`: `d log(1 - tanh(u)^2) / du = -2 tanh(u)`, with
/// `a = tanh(u)` the value of the node `action`.
pub(super) fn backward_log_det<T: Scalar>(u: Var, action: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    if !bp.wants(u) {
        return;
    }
    let a = bp.value(action);
    let cols = a.cols().max(1);
    let minus_2 = T::from_f64(-2.0);
    let slot = bp.slot(u);
    for ((s, a), &gr) in slot.data_mut().chunks_mut(cols).zip(a.data().chunks(cols)).zip(g.data()) {
        for (si, &ai) in s.iter_mut().zip(a) {
            *si += gr * (minus_2 * ai);
        }
    }
}
