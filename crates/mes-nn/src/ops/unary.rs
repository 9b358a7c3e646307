//! Element-wise unary ops: scaling, shifts, activations, `exp`, `log`, ...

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
    #[inline]
    fn apply(&self, x: T) -> T {
        match *self {
            UnaryKind::Scale(s) => x * s,
            UnaryKind::AddScalar(s) => x + s,
            UnaryKind::Relu => x.max(T::ZERO),
            UnaryKind::Tanh => x.tanh(),
            UnaryKind::Exp => x.exp(),
            UnaryKind::Log => x.ln(),
            UnaryKind::Softplus => softplus(x),
            UnaryKind::Square => x * x,
            UnaryKind::Clamp(lo, hi) => x.max(lo).min(hi),
        }
    }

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

impl<T: Scalar> Graph<'_, T> {
    fn unary(&mut self, kind: UnaryKind<T>, a: Var) -> Var {
        let (rows, cols) = self.value(a).shape();
        let mut out = self.alloc(rows, cols);
        for (o, &x) in out.data_mut().iter_mut().zip(self.value(a).data()) {
            *o = kind.apply(x);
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
    let slot = bp.slot(a);
    for (((s, &xi), &yi), &gi) in slot.data_mut().iter_mut().zip(x.data()).zip(out.data()).zip(g.data()) {
        *s += gi * kind.derivative(xi, yi);
    }
}
