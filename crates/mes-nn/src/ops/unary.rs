//! Element-wise unary ops: scaling, shifts, activations, `exp`, `log`, ...

use multiversion::multiversion;

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum UnaryKind<T> {
    Scale(T),
    AddScalar(T),
    Relu,
    Tanh,
    Exp,
    Log,
    Softplus,
    Square,
    Sqrt,
    Clamp(T, T),
}

/// `ln(1 + e^x)` without overflow: `max(x, 0) + ln(1 + e^-|x|)`.
#[inline]
pub(crate) fn softplus<T: Scalar>(x: T) -> T {
    x.max(T::ZERO) + (T::ZERO - x.abs()).exp().ln_1p()
}

#[inline]
fn sigmoid<T: Scalar>(x: T) -> T {
    if x >= T::ZERO {
        T::ONE / (T::ONE + (T::ZERO - x).exp())
    } else {
        let e = x.exp();
        e / (T::ONE + e)
    }
}

impl<T: Scalar> UnaryKind<T> {
    /// d out / d x from the input `x` and the output `y`.
    #[inline]
    fn derivative(&self, x: T, y: T) -> T {
        match *self {
            UnaryKind::Scale(s) => s,
            UnaryKind::AddScalar(_) => T::ONE,
            UnaryKind::Relu => {
                if x > T::ZERO {
                    T::ONE
                } else {
                    T::ZERO
                }
            }
            UnaryKind::Tanh => T::ONE - y * y,
            UnaryKind::Exp => y,
            UnaryKind::Log => T::ONE / x,
            UnaryKind::Softplus => sigmoid(x),
            UnaryKind::Square => x + x,
            UnaryKind::Sqrt => T::ONE / (y + y),
            // As PyTorch: the gradient passes where lo <= x <= hi.
            UnaryKind::Clamp(lo, hi) => {
                if x >= lo && x <= hi {
                    T::ONE
                } else {
                    T::ZERO
                }
            }
        }
    }
}

/// `out = f(x)` element-wise. Each kind calls this with its own closure,
/// so the loop is monomorphised per kind and vectorises (a `match` per
/// element would not).
/// Long tensors are done in two halves on the two lanes of [`crate::join`]
/// when the thread count is above one (element-wise: the same bits).
#[inline]
fn map_into<T: Scalar>(out: &mut [T], x: &[T], f: impl Fn(T) -> T + Sync) {
    let run = |out: &mut [T], x: &[T]| map_run(out, x, &f);
    match halves(out.len()) {
        Some(h) => {
            let ((o0, o1), (x0, x1)) = (out.split_at_mut(h), x.split_at(h));
            crate::join(|| run(o0, x0), || run(o1, x1));
        }
        None => run(out, x),
    }
}

/// `s += g * f(x, y)` element-wise, monomorphised per kind as [`map_into`].
/// A `fresh` (stale) `s` is written as `0 + g * f(x, y)`: the bits of
/// zeroing it first and adding (`-0` becomes `+0` alike), without the
/// zeroing pass.
#[inline]
pub(super) fn accumulate_into<T: Scalar>(
    s: &mut [T],
    x: &[T],
    y: &[T],
    g: &[T],
    fresh: bool,
    f: impl Fn(T, T) -> T + Sync,
) {
    let run = |s: &mut [T], x: &[T], y: &[T], g: &[T]| accumulate_run(s, (x, y, g), fresh, &f);
    match halves(s.len()) {
        Some(h) => {
            let ((s0, s1), (x0, x1)) = (s.split_at_mut(h), x.split_at(h));
            let ((y0, y1), (g0, g1)) = (y.split_at(h), g.split_at(h));
            crate::join(|| run(s0, x0, y0, g0), || run(s1, x1, y1, g1));
        }
        None => run(s, x, y, g),
    }
}

/// The loop of [`map_into`], compiled for AVX-512 and AVX2 too (the same
/// IEEE operations at any width, so the same bits).
#[multiversion(targets("x86_64+avx512f+avx512vl+fma", "x86_64+avx2+fma"))]
fn map_run<T: Scalar, F: Fn(T) -> T>(out: &mut [T], x: &[T], f: &F) {
    for (o, &xi) in out.iter_mut().zip(x) {
        *o = f(xi);
    }
}

/// The loop of [`accumulate_into`], compiled as [`map_run`].
#[multiversion(targets("x86_64+avx512f+avx512vl+fma", "x86_64+avx2+fma"))]
fn accumulate_run<T: Scalar, F: Fn(T, T) -> T>(s: &mut [T], (x, y, g): (&[T], &[T], &[T]), fresh: bool, f: &F) {
    let n = s.len();
    let (x, y, g) = (&x[..n], &y[..n], &g[..n]);
    if fresh {
        for i in 0..n {
            s[i] = T::ZERO + g[i] * f(x[i], y[i]);
        }
    } else {
        for i in 0..n {
            s[i] += g[i] * f(x[i], y[i]);
        }
    }
}

/// Where to cut an element-wise pass over `len` values in two, if at all
/// (below 32k values the fork costs more than half the pass).
fn halves(len: usize) -> Option<usize> {
    (len >= 1 << 15 && crate::threads() > 1).then(|| len / 32 * 16)
}

impl<T: Scalar> Graph<'_, T> {
    fn unary(&mut self, kind: UnaryKind<T>, a: Var) -> Var {
        let (rows, cols) = self.value(a).shape();
        let mut out = self.alloc(rows, cols);
        let (o, x) = (out.data_mut(), self.value(a).data());
        match kind {
            UnaryKind::Scale(s) => map_into(o, x, |v| v * s),
            UnaryKind::AddScalar(s) => map_into(o, x, |v| v + s),
            UnaryKind::Relu => map_into(o, x, |v| if v > T::ZERO { v } else { T::ZERO }),
            UnaryKind::Tanh => map_into(o, x, T::tanh),
            UnaryKind::Exp => map_into(o, x, T::exp),
            UnaryKind::Log => map_into(o, x, T::ln),
            UnaryKind::Softplus => map_into(o, x, softplus),
            UnaryKind::Square => map_into(o, x, |v| v * v),
            UnaryKind::Sqrt => map_into(o, x, T::sqrt),
            UnaryKind::Clamp(lo, hi) => map_into(o, x, |v| v.max(lo).min(hi)),
        }
        self.push(out, Op::Unary(kind, a))
    }

    /// `s * a`.
    pub fn scale(&mut self, a: Var, s: T) -> Var {
        self.unary(UnaryKind::Scale(s), a)
    }

    /// `-a`.
    pub fn neg(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Scale(T::ZERO - T::ONE), a)
    }

    /// `a + s` for a constant `s`.
    pub fn add_scalar(&mut self, a: Var, s: T) -> Var {
        self.unary(UnaryKind::AddScalar(s), a)
    }

    /// `max(a, 0)`; the gradient at 0 is 0.
    pub fn relu(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Relu, a)
    }

    pub fn tanh(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Tanh, a)
    }

    pub fn exp(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Exp, a)
    }

    /// Natural logarithm.
    pub fn log(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Log, a)
    }

    /// `ln(1 + e^a)`, computed without overflow.
    pub fn softplus(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Softplus, a)
    }

    /// `a^2` element-wise.
    pub fn square(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Square, a)
    }

    /// `sqrt(a)`; its gradient is infinite at 0, so add a small constant first
    /// when `a` can be 0 (as in a norm).
    pub fn sqrt(&mut self, a: Var) -> Var {
        self.unary(UnaryKind::Sqrt, a)
    }

    /// `min(max(a, lo), hi)` (the SAC log-std clamp).
    pub fn clamp(&mut self, a: Var, lo: T, hi: T) -> Var {
        self.unary(UnaryKind::Clamp(lo, hi), a)
    }
}

pub(super) fn backward<T: Scalar>(
    kind: &UnaryKind<T>,
    a: Var,
    out: &Tensor<T>,
    g: &Tensor<T>,
    bp: &mut Backprop<'_, '_, T>,
) {
    if !bp.wants(a) {
        return;
    }
    let x = bp.value(a);
    let (slot, fresh) = bp.slot_or_fresh(a);
    let (s, x, y, g) = (slot.data_mut(), x.data(), out.data(), g.data());
    match *kind {
        UnaryKind::Relu => accumulate_into(s, x, y, g, fresh, |x, _| if x > T::ZERO { T::ONE } else { T::ZERO }),
        UnaryKind::Tanh => accumulate_into(s, x, y, g, fresh, |_, y| T::ONE - y * y),
        UnaryKind::Square => accumulate_into(s, x, y, g, fresh, |x, _| x + x),
        other => accumulate_into(s, x, y, g, fresh, |x, y| other.derivative(x, y)),
    }
}
