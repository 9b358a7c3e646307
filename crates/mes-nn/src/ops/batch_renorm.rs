//! Batch renormalisation of each column over the batch (Ioffe 2017), beyond
//! the paper: CrossQ's critics (Bhatt et al. 2024) normalise every hidden
//! layer with it, so that `(s, a)` and `(s', a')` in one joint batch share
//! statistics and no target network is needed.
//!
//! In training mode the batch's mean and (unbiased) variance normalise, with
//! the renorm correction `r`, `d` towards the running statistics once it is
//! on (both held constant in the gradient, as the paper and sb3-contrib do);
//! in evaluation mode the running statistics normalise (an affine map).

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

/// Added to the variance before the square root (sb3-contrib's 0.001).
pub const BATCH_RENORM_EPS: f64 = 1e-3;
/// Bounds of the renorm correction (sb3-contrib's `rmax`, `dmax`).
pub const R_MAX: f64 = 3.0;
pub const D_MAX: f64 = 5.0;

/// Per column, what the forward used and the backward needs.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RenormCache<T> {
    /// Batch statistics took part (training mode); false: running ones.
    pub batch: bool,
    /// The batch mean and unbiased variance (training mode only).
    pub mean: Vec<T>,
    pub var: Vec<T>,
    /// `d / r` per column (0 without the correction).
    pub d_over_r: Vec<T>,
    /// `1 / r^2` per column (1 without the correction).
    pub inv_r2: Vec<T>,
    /// The centre `m` and `1 / sqrt(v + eps)` that normalised.
    pub centre: Vec<T>,
    pub inv_std: Vec<T>,
}

/// Running statistics of one normalised layer, `1 x n` each.
#[derive(Clone, Copy, Debug)]
pub struct Running<'a, T> {
    pub mean: &'a [T],
    pub var: &'a [T],
}

impl<T: Scalar> Graph<'_, T> {
    /// Training mode on `x` (`B x n`, `B >= 2`): normalised by the batch's
    /// statistics; with `correct`, renormalised towards `running` (`r =
    /// clamp(sigma_B / sigma, 1/3, 3)`, `d = clamp((mu_B - mu) / sigma, -5,
    /// 5)`, constants). The batch mean and variance are kept for
    /// [`Graph::batch_stats`].
    pub fn batch_renorm_train(
        &mut self,
        x: Var,
        gain: Var,
        offset: Var,
        running: Running<'_, T>,
        correct: bool,
    ) -> Var {
        let (rows, cols) = self.value(x).shape();
        check_shapes(self, x, gain, offset, running);
        assert!(rows >= 2, "batch_renorm_train: a batch of {rows} row has no variance");
        let eps = T::from_f64(BATCH_RENORM_EPS);
        let n = T::from_f64(rows as f64);
        let xv = self.value(x);
        let mut c = RenormCache {
            batch: true,
            mean: vec![T::ZERO; cols],
            var: vec![T::ZERO; cols],
            d_over_r: vec![T::ZERO; cols],
            inv_r2: vec![T::ONE; cols],
            centre: vec![T::ZERO; cols],
            inv_std: vec![T::ZERO; cols],
        };
        for r in 0..rows {
            for (m, &v) in c.mean.iter_mut().zip(xv.row(r)) {
                *m += v;
            }
        }
        c.mean.iter_mut().for_each(|m| *m /= n);
        for r in 0..rows {
            for ((s, &v), &m) in c.var.iter_mut().zip(xv.row(r)).zip(&c.mean) {
                *s += (v - m) * (v - m);
            }
        }
        let unbiased = T::from_f64((rows - 1) as f64);
        c.var.iter_mut().for_each(|s| *s /= unbiased);
        for j in 0..cols {
            let (mu, var) = (c.mean[j], c.var[j]);
            let (mut mean, mut v) = (mu, var);
            if correct {
                let sigma_run = (running.var[j] + eps).sqrt();
                let batch_std = (var + eps).sqrt();
                let r = clamp(batch_std / sigma_run, T::ONE / T::from_f64(R_MAX), T::from_f64(R_MAX));
                let d = clamp((mu - running.mean[j]) / sigma_run, -T::from_f64(D_MAX), T::from_f64(D_MAX));
                c.d_over_r[j] = d / r;
                c.inv_r2[j] = T::ONE / (r * r);
                mean = mu - c.d_over_r[j] * var.sqrt();
                v = var * c.inv_r2[j];
            }
            c.centre[j] = mean;
            c.inv_std[j] = T::ONE / (v + eps).sqrt();
        }
        self.renorm_apply(x, gain, offset, c)
    }

    /// Evaluation mode: `gain (x - mean) / sqrt(var + eps) + offset` with
    /// the running statistics (constants).
    pub fn batch_renorm_eval(&mut self, x: Var, gain: Var, offset: Var, running: Running<'_, T>) -> Var {
        check_shapes(self, x, gain, offset, running);
        let eps = T::from_f64(BATCH_RENORM_EPS);
        let cols = running.mean.len();
        let c = RenormCache {
            batch: false,
            mean: Vec::new(),
            var: Vec::new(),
            d_over_r: vec![T::ZERO; cols],
            inv_r2: vec![T::ONE; cols],
            centre: running.mean.to_vec(),
            inv_std: running.var.iter().map(|&v| T::ONE / (v + eps).sqrt()).collect(),
        };
        self.renorm_apply(x, gain, offset, c)
    }

    /// The batch mean and unbiased variance a [`Graph::batch_renorm_train`]
    /// node normalised with; `None` for any other node.
    pub fn batch_stats(&self, node: Var) -> Option<(&[T], &[T])> {
        match self.op(node) {
            Op::BatchRenorm(_, _, _, c) if c.batch => Some((&c.mean, &c.var)),
            _ => None,
        }
    }

    fn renorm_apply(&mut self, x: Var, gain: Var, offset: Var, c: RenormCache<T>) -> Var {
        let (rows, cols) = self.value(x).shape();
        let mut out = self.alloc(rows, cols);
        let (xv, gv, ov) = (self.value(x), self.value(gain), self.value(offset));
        for r in 0..rows {
            let o = out.row_mut(r);
            for (j, (o, &v)) in o.iter_mut().zip(xv.row(r)).enumerate() {
                *o = gv.data()[j] * ((v - c.centre[j]) * c.inv_std[j]) + ov.data()[j];
            }
        }
        self.push(out, Op::BatchRenorm(x, gain, offset, Box::new(c)))
    }
}

fn clamp<T: Scalar>(v: T, lo: T, hi: T) -> T {
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

fn check_shapes<T: Scalar>(g: &Graph<'_, T>, x: Var, gain: Var, offset: Var, running: Running<'_, T>) {
    let cols = g.value(x).cols();
    let (gs, os) = (g.value(gain).shape(), g.value(offset).shape());
    let ok = gs == (1, cols) && os == (1, cols) && running.mean.len() == cols && running.var.len() == cols;
    assert!(ok, "batch_renorm: x has {cols} columns, gain {gs:?}, offset {os:?}, running {}", running.mean.len());
}

/// With `D_i = g_i gain` per column, `S1 = sum D_i`, `S2 = sum D_i (x_i -
/// m)`, `mu`, `s^2` the batch mean and unbiased variance, `m = mu - (d/r)
/// s`, `v = s^2 / r^2`, `inv = 1 / sqrt(v + eps)`:
/// `dx_j = inv (D_j - (1/B - (d/r) (x_j - mu) / ((B-1) s)) S1)
///        - inv^3 (x_j - mu) / ((B-1) r^2) S2`;
/// in evaluation mode `dx_j = inv D_j`. `dgain = sum g xhat`, `doffset = sum g`.
pub(super) fn backward<T: Scalar>(
    (x, gain, offset): (Var, Var, Var),
    c: &RenormCache<T>,
    g: &Tensor<T>,
    bp: &mut Backprop<'_, '_, T>,
) {
    let (xv, gv) = (bp.value(x), bp.value(gain));
    let (rows, cols) = xv.shape();
    let gain_v = gv.data();
    let (wants_x, wants_gain, wants_offset) = (bp.wants(x), bp.wants(gain), bp.wants(offset));
    if wants_gain || wants_offset {
        let (mut dg_t, mut dof_t) = (bp.scratch(1, cols), bp.scratch(1, cols));
        // Slices taken once: every `data_mut` call marks packed forms stale.
        let (dg, dof) = (dg_t.data_mut(), dof_t.data_mut());
        dg.fill(T::ZERO);
        dof.fill(T::ZERO);
        for r in 0..rows {
            let (xr, gr) = (xv.row(r), g.row(r));
            for j in 0..cols {
                dg[j] += gr[j] * (xr[j] - c.centre[j]) * c.inv_std[j];
                dof[j] += gr[j];
            }
        }
        let (dg, dof) = (dg_t, dof_t);
        if wants_gain {
            let slot = bp.slot(gain).data_mut();
            slot.iter_mut().zip(dg.data()).for_each(|(s, &v)| *s += v);
        }
        if wants_offset {
            let slot = bp.slot(offset).data_mut();
            slot.iter_mut().zip(dof.data()).for_each(|(s, &v)| *s += v);
        }
        bp.recycle(dg);
        bp.recycle(dof);
    }
    if !wants_x {
        return;
    }
    if !c.batch {
        for r in 0..rows {
            let gr = g.row(r);
            let slot = bp.slot(x).row_mut(r);
            for j in 0..cols {
                slot[j] += gr[j] * gain_v[j] * c.inv_std[j];
            }
        }
        return;
    }
    let (mut a_t, mut b_t) = (bp.scratch(1, cols), bp.scratch(1, cols));
    let (a, b) = (a_t.data_mut(), b_t.data_mut());
    // S1 into a, S2 into b first.
    a.fill(T::ZERO);
    b.fill(T::ZERO);
    for r in 0..rows {
        let (xr, gr) = (xv.row(r), g.row(r));
        for j in 0..cols {
            let d = gr[j] * gain_v[j];
            a[j] += d;
            b[j] += d * (xr[j] - c.centre[j]);
        }
    }
    let n = T::from_f64(rows as f64);
    let n1 = T::from_f64((rows - 1) as f64);
    // Per column: dx_j = inv D_j + a (x_j - mu) + b, with these constants.
    for j in 0..cols {
        let (s1, s2, inv) = (a[j], b[j], c.inv_std[j]);
        let s = c.var[j].sqrt();
        // The correction's pull through sqrt(s^2) (0 when d = 0 or s = 0).
        let through_sigma = if c.d_over_r[j] == T::ZERO || s == T::ZERO { T::ZERO } else { c.d_over_r[j] / (n1 * s) };
        a[j] = inv * through_sigma * s1 - inv * inv * inv * c.inv_r2[j] / n1 * s2;
        b[j] = -inv * s1 / n;
    }
    for r in 0..rows {
        let (xr, gr) = (xv.row(r), g.row(r));
        let slot = bp.slot(x).row_mut(r);
        for j in 0..cols {
            slot[j] += c.inv_std[j] * gr[j] * gain_v[j] + a[j] * (xr[j] - c.mean[j]) + b[j];
        }
    }
    bp.recycle(a_t);
    bp.recycle(b_t);
}
