//! Layer normalisation of each row (Ba, Kiros and Hinton 2016), beyond the
//! paper: `critic_norm = "layer"` puts it after each hidden layer of the
//! critics, as RLPD and DroQ do, to keep values of actions outside the
//! replay buffer from running away.

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

/// Added to the variance before the square root (PyTorch's default).
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// `out = gain * (x - mean) / sqrt(var + eps) + offset` over one row;
/// returns `1 / sqrt(var + eps)`. The variance is the biased one (over
/// `n`, as PyTorch's `LayerNorm`).
pub(crate) fn layer_norm_row<T: Scalar>(x: &[T], gain: &[T], offset: &[T], out: &mut [T]) -> T {
    let n = T::from_f64(x.len() as f64);
    let mean = x.iter().fold(T::ZERO, |s, &v| s + v) / n;
    let var = x.iter().fold(T::ZERO, |s, &v| s + (v - mean) * (v - mean)) / n;
    let inv_std = T::ONE / (var + T::from_f64(LAYER_NORM_EPS)).sqrt();
    for (((o, &v), &g), &b) in out.iter_mut().zip(x).zip(gain).zip(offset) {
        *o = g * ((v - mean) * inv_std) + b;
    }
    inv_std
}

impl<T: Scalar> Graph<'_, T> {
    /// [`layer_norm_row`] on each row of `x` (`B x n`), with the `1 x n`
    /// rows `gain` and `offset`.
    pub fn layer_norm(&mut self, x: Var, gain: Var, offset: Var) -> Var {
        let (rows, cols) = self.value(x).shape();
        let (gs, os) = (self.value(gain).shape(), self.value(offset).shape());
        assert!(gs == (1, cols) && os == (1, cols), "layer_norm: x {rows}x{cols}, gain {gs:?}, offset {os:?}");
        let mut out = self.alloc(rows, cols);
        for r in 0..rows {
            let (xv, gv, ov) = (self.value(x), self.value(gain), self.value(offset));
            layer_norm_row(xv.row(r), gv.data(), ov.data(), out.row_mut(r));
        }
        self.push(out, Op::LayerNorm(x, gain, offset))
    }
}

/// With `xhat = (x - mean) inv_std` and `d = g * gain`:
/// `dx = inv_std (d - mean(d) - xhat mean(d xhat))`,
/// `dgain += sum over rows of g xhat`, `doffset += sum over rows of g`.
pub(super) fn backward<T: Scalar>((x, gain, offset): (Var, Var, Var), g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let (xv, gv) = (bp.value(x), bp.value(gain));
    let (rows, cols) = xv.shape();
    let n = T::from_f64(cols as f64);
    let (mut xhat_t, mut d_t) = (bp.scratch(1, cols), bp.scratch(1, cols));
    // Slices taken once: every `data_mut` call marks packed forms stale.
    let (xhat, d, gain_v) = (xhat_t.data_mut(), d_t.data_mut(), gv.data());
    let (wants_x, wants_gain, wants_offset) = (bp.wants(x), bp.wants(gain), bp.wants(offset));
    for r in 0..rows {
        let (xr, gr) = (xv.row(r), g.row(r));
        let mean = xr.iter().fold(T::ZERO, |s, &v| s + v) / n;
        let var = xr.iter().fold(T::ZERO, |s, &v| s + (v - mean) * (v - mean)) / n;
        let inv_std = T::ONE / (var + T::from_f64(LAYER_NORM_EPS)).sqrt();
        for c in 0..cols {
            xhat[c] = (xr[c] - mean) * inv_std;
            d[c] = gr[c] * gain_v[c];
        }
        if wants_x {
            let mean_d = d.iter().fold(T::ZERO, |s, &v| s + v) / n;
            let mean_dx = d.iter().zip(xhat.iter()).fold(T::ZERO, |s, (&a, &b)| s + a * b) / n;
            let slot = bp.slot(x).row_mut(r);
            for c in 0..cols {
                slot[c] += inv_std * (d[c] - mean_d - xhat[c] * mean_dx);
            }
        }
        if wants_gain {
            let slot = bp.slot(gain).data_mut();
            for c in 0..cols {
                slot[c] += gr[c] * xhat[c];
            }
        }
        if wants_offset {
            let slot = bp.slot(offset).data_mut();
            for c in 0..cols {
                slot[c] += gr[c];
            }
        }
    }
    bp.recycle(xhat_t);
    bp.recycle(d_t);
}
