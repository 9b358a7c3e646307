//! Element-wise binary ops with broadcasting, and the element-wise minimum.
//!
//! Broadcasting follows NumPy for 2-D shapes: each dimension must be equal
//! or 1 in one operand, so `x (B x n) + bias (1 x n)`, `logp (B x 1) * alpha
//! (1 x 1)` and `mu (B x n) + std (B x n) * eps` are all one op.

use crate::graph::{Backprop, Graph, Var};
use crate::ops::Op;
use crate::{Scalar, Tensor};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BinaryKind {
    Add,
    Sub,
    Mul,
}

fn broadcast_shape(a: (usize, usize), b: (usize, usize), op: &str) -> (usize, usize) {
    let dim = |x: usize, y: usize| {
        if x == y || y == 1 {
            x
        } else if x == 1 {
            y
        } else {
            panic!("{op}: shapes {a:?} and {b:?} do not broadcast")
        }
    };
    (dim(a.0, b.0), dim(a.1, b.1))
}

/// Flat index into a tensor of `shape` broadcast to the output at `(r, c)`.
#[inline]
fn at(shape: (usize, usize), r: usize, c: usize) -> usize {
    let r = if shape.0 == 1 { 0 } else { r };
    let c = if shape.1 == 1 { 0 } else { c };
    r * shape.1 + c
}

/// `out[c] = f(a[c], b[c])` where a one-element row repeats along the row.
#[inline]
fn zip_broadcast<T: Scalar>(out: &mut [T], a: &[T], b: &[T], f: impl Fn(T, T) -> T) {
    match (a.len(), b.len()) {
        (x, y) if x == y => out.iter_mut().zip(a.iter().zip(b)).for_each(|(o, (&x, &y))| *o = f(x, y)),
        (1, _) => out.iter_mut().zip(b).for_each(|(o, &y)| *o = f(a[0], y)),
        _ => out.iter_mut().zip(a).for_each(|(o, &x)| *o = f(x, b[0])),
    }
}

impl<T: Scalar> Graph<'_, T> {
    /// `a + b` with broadcasting (bias add: `x + b` with `b` of `1 x n`).
    pub fn add(&mut self, a: Var, b: Var) -> Var {
        self.binary(BinaryKind::Add, a, b)
    }

    /// `a - b` with broadcasting.
    pub fn sub(&mut self, a: Var, b: Var) -> Var {
        self.binary(BinaryKind::Sub, a, b)
    }

    /// `a * b` element-wise, with broadcasting.
    pub fn mul(&mut self, a: Var, b: Var) -> Var {
        self.binary(BinaryKind::Mul, a, b)
    }

    fn binary(&mut self, kind: BinaryKind, a: Var, b: Var) -> Var {
        let (sa, sb) = (self.value(a).shape(), self.value(b).shape());
        let shape = broadcast_shape(sa, sb, &format!("{kind:?}"));
        let mut out = self.alloc(shape.0, shape.1);
        let (av, bv) = (self.value(a), self.value(b));
        for r in 0..shape.0 {
            let ar = av.row(if sa.0 == 1 { 0 } else { r });
            let br = bv.row(if sb.0 == 1 { 0 } else { r });
            let o = out.row_mut(r);
            match kind {
                BinaryKind::Add => zip_broadcast(o, ar, br, |x, y| x + y),
                BinaryKind::Sub => zip_broadcast(o, ar, br, |x, y| x - y),
                BinaryKind::Mul => zip_broadcast(o, ar, br, |x, y| x * y),
            }
        }
        self.push(out, Op::Binary(kind, a, b))
    }

    /// Element-wise minimum of two same-shape tensors (the twin-Q min, eq. 7).
    /// The gradient goes to `a` where `a <= b`, else to `b`.
    pub fn minimum(&mut self, a: Var, b: Var) -> Var {
        let shape = self.value(a).shape();
        assert_eq!(shape, self.value(b).shape(), "minimum: {shape:?} vs {:?}", self.value(b).shape());
        let mut out = self.alloc(shape.0, shape.1);
        let (av, bv) = (self.value(a), self.value(b));
        for (o, (&x, &y)) in out.data_mut().iter_mut().zip(av.data().iter().zip(bv.data())) {
            *o = if x <= y { x } else { y };
        }
        self.push(out, Op::Min(a, b))
    }
}

/// Adds `sign * g` (times `factor`, the other operand of a product) into
/// `slot`, summing over the dimensions `slot` was broadcast along.
fn accumulate<T: Scalar>(slot: &mut Tensor<T>, g: &Tensor<T>, factor: Option<&Tensor<T>>, sign: T) {
    let shape = slot.shape();
    let (rows, cols) = g.shape();
    let fshape = factor.map(Tensor::shape);
    let out = slot.data_mut();
    for r in 0..rows {
        for c in 0..cols {
            let mut v = g.get(r, c) * sign;
            if let (Some(f), Some(fs)) = (factor, fshape) {
                v *= f.data()[at(fs, r, c)];
            }
            out[at(shape, r, c)] += v;
        }
    }
}

pub(super) fn backward<T: Scalar>(kind: BinaryKind, a: Var, b: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let (av, bv) = (bp.value(a), bp.value(b));
    let neg = T::ZERO - T::ONE;
    if bp.wants(a) {
        let factor = (kind == BinaryKind::Mul).then_some(bv);
        accumulate(bp.slot(a), g, factor, T::ONE);
    }
    if bp.wants(b) {
        let (factor, sign) = match kind {
            BinaryKind::Add => (None, T::ONE),
            BinaryKind::Sub => (None, neg),
            BinaryKind::Mul => (Some(av), T::ONE),
        };
        accumulate(bp.slot(b), g, factor, sign);
    }
}

pub(super) fn backward_min<T: Scalar>(a: Var, b: Var, g: &Tensor<T>, bp: &mut Backprop<'_, '_, T>) {
    let (av, bv) = (bp.value(a), bp.value(b));
    for (v, take_a) in [(a, true), (b, false)] {
        if !bp.wants(v) {
            continue;
        }
        let slot = bp.slot(v);
        for (i, s) in slot.data_mut().iter_mut().enumerate() {
            let a_wins = av.data()[i] <= bv.data()[i];
            if a_wins == take_a {
                *s += g.data()[i];
            }
        }
    }
}
