//! The tape: a record of tensor operations and their reverse-mode gradients.
//!
//! Build a loss by calling ops on a [`Graph`]; every op appends a node to the
//! tape, so the tape is already in topological order and [`Graph::backward`]
//! walks it once from the end. Parameters are *borrowed*, not copied
//! ([`Graph::param`]): a forward pass of a 1.6 MB network costs no weight
//! copies. Nodes that no parameter feeds into get no gradient, so frozen
//! networks (e.g. Q in the policy loss) cost only their forward pass and the
//! product that carries the gradient through them.

use std::borrow::Cow;

use crate::matmul::Keep;
use crate::ops::Op;
use crate::{NnError, Precision, Scalar, Tensor, TensorPool};

/// A handle to a node of one [`Graph`]. Only meaningful for the graph that made it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Var(pub(crate) usize);

/// A tape of operations with their values and, after [`Graph::backward`], gradients.
///
/// Its matrix products, forward and backward, run in the [`Precision`] it
/// was made with (this thread's [`crate::precision`]), see [`Graph::set_precision`].
#[derive(Debug)]
pub struct Graph<'a, T: Scalar = f32> {
    values: Vec<Cow<'a, Tensor<T>>>,
    ops: Vec<Op<T>>,
    needs_grad: Vec<bool>,
    grads: Vec<Option<Tensor<T>>>,
    pool: TensorPool<T>,
    precision: Precision,
}

impl<T: Scalar> Default for Graph<'_, T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<'a, T: Scalar> Graph<'a, T> {
    pub fn new() -> Self {
        Self::with_pool(TensorPool::new())
    }

    /// A graph that takes its buffers from `pool` (see [`Graph::into_pool`]).
    pub fn with_pool(pool: TensorPool<T>) -> Self {
        let precision = crate::precision();
        Self { values: Vec::new(), ops: Vec::new(), needs_grad: Vec::new(), grads: Vec::new(), pool, precision }
    }

    /// The precision of this tape's matrix products.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Sets the precision of the products recorded from now on and of the
    /// whole backward pass (bf16 applies to f32 tapes only; on a machine
    /// without bf16 products it is f32: [`Precision::resolved`]).
    pub fn set_precision(&mut self, precision: Precision) {
        self.precision = precision.resolved();
    }

    /// Ends the graph, returning every buffer it owned to the pool.
    pub fn into_pool(mut self) -> TensorPool<T> {
        for v in self.values.drain(..) {
            if let Cow::Owned(t) = v {
                self.pool.recycle(t);
            }
        }
        for g in self.grads.drain(..).flatten() {
            self.pool.recycle(g);
        }
        self.pool
    }

    /// A tensor for an op's output, from the pool. Its contents are stale:
    /// every op writes each element of its output.
    pub(crate) fn alloc(&mut self, rows: usize, cols: usize) -> Tensor<T> {
        self.pool.overwritten(rows, cols)
    }

    /// Number of nodes on the tape.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Data that receives no gradient (observations, targets), owned by the graph.
    pub fn input(&mut self, value: Tensor<T>) -> Var {
        self.push_leaf(Cow::Owned(value), false)
    }

    /// A borrowed tensor that receives no gradient (a frozen network's weights).
    pub fn constant(&mut self, value: &'a Tensor<T>) -> Var {
        self.push_leaf(Cow::Borrowed(value), false)
    }

    /// A borrowed parameter whose gradient [`Graph::backward`] computes.
    pub fn param(&mut self, value: &'a Tensor<T>) -> Var {
        self.push_leaf(Cow::Borrowed(value), true)
    }

    /// [`Graph::param`] for every tensor, in order.
    pub fn params(&mut self, values: impl IntoIterator<Item = &'a Tensor<T>>) -> Vec<Var> {
        values.into_iter().map(|v| self.param(v)).collect()
    }

    /// [`Graph::constant`] for every tensor, in order.
    pub fn constants(&mut self, values: impl IntoIterator<Item = &'a Tensor<T>>) -> Vec<Var> {
        values.into_iter().map(|v| self.constant(v)).collect()
    }

    /// Whether a product reading `v` as its right operand may keep the
    /// packed form with the tensor: for borrowed leaves (a network's
    /// weights, which outlive the tape and change once per optimiser step).
    pub(crate) fn keep(&self, v: Var) -> Keep {
        keep_of(&self.values, &self.ops, v)
    }

    /// The op that made a node.
    pub(crate) fn op(&self, v: Var) -> &Op<T> {
        &self.ops[v.0]
    }

    /// The value of a node.
    pub fn value(&self, v: Var) -> &Tensor<T> {
        &self.values[v.0]
    }

    /// The gradient of the last [`Graph::backward`]'s loss with respect to
    /// the leaf `v` (a [`Graph::param`]); `None` when nothing reached it.
    /// Gradients of intermediate nodes are recycled during the sweep.
    pub fn grad(&self, v: Var) -> Option<&Tensor<T>> {
        self.grads.get(v.0).and_then(Option::as_ref)
    }

    /// Takes the gradients of `vars` out of the graph, zeros where none reached.
    pub fn take_grads(&mut self, vars: &[Var]) -> Vec<Tensor<T>> {
        vars.iter()
            .map(|v| {
                let (rows, cols) = self.values[v.0].shape();
                self.grads.get_mut(v.0).and_then(Option::take).unwrap_or_else(|| Tensor::zeros(rows, cols))
            })
            .collect()
    }

    fn push_leaf(&mut self, value: Cow<'a, Tensor<T>>, needs_grad: bool) -> Var {
        self.values.push(value);
        self.ops.push(Op::Leaf);
        self.needs_grad.push(needs_grad);
        Var(self.values.len() - 1)
    }

    /// Appends the result of an op; it needs a gradient if any input does.
    pub(crate) fn push(&mut self, value: Tensor<T>, op: Op<T>) -> Var {
        let mut needs = false;
        op.for_each_input(|v| needs |= self.needs_grad[v.0]);
        self.values.push(Cow::Owned(value));
        self.ops.push(op);
        self.needs_grad.push(needs);
        Var(self.values.len() - 1)
    }

    /// Reverse-mode sweep from a `1 x 1` loss, filling [`Graph::grad`].
    pub fn backward(&mut self, loss: Var) -> Result<(), NnError> {
        self.backward_seeded(Some(loss), &[])
    }

    /// [`Graph::backward`] of `loss + sum_i sum(v_i * G_i)` over the
    /// `(v_i, G_i)` of `seeds` (`loss` optional), without recording those
    /// terms: each `v_i` starts the sweep with the gradient `0 + G_i`, the
    /// bits the recorded terms' backward gives it. A tape that continues
    /// another tape's backward pass takes the gradients reaching its cut
    /// nodes this way; recorded, each term cost a product, a sequential sum
    /// and two broadcasting passes over its node (256 x 256 in SAC's update).
    pub fn backward_seeded(&mut self, loss: Option<Var>, seeds: &[(Var, &Tensor<T>)]) -> Result<(), NnError> {
        if let Some(loss) = loss {
            let shape = self.values[loss.0].shape();
            if shape != (1, 1) {
                return Err(NnError::Shape(format!("backward needs a 1x1 loss, got {}x{}", shape.0, shape.1)));
            }
        }
        for &(v, seed) in seeds {
            let want = self.values[v.0].shape();
            if seed.shape() != want {
                return Err(NnError::Shape(format!("backward seed {:?} for a node of {want:?}", seed.shape())));
            }
        }
        for g in std::mem::take(&mut self.grads).into_iter().flatten() {
            self.pool.recycle(g);
        }
        self.grads = (0..self.values.len()).map(|_| None).collect();
        if let Some(loss) = loss {
            let mut seed = self.pool.zeros(1, 1);
            seed.data_mut()[0] = T::ONE;
            self.grads[loss.0] = Some(seed);
        }
        for &(v, given) in seeds {
            let (rows, cols) = given.shape();
            let slot = self.grads[v.0].get_or_insert_with(|| self.pool.zeros(rows, cols));
            for (s, &x) in slot.data_mut().iter_mut().zip(given.data()) {
                *s += x;
            }
        }
        let Some(last) = seeds.iter().map(|(v, _)| v.0).chain(loss.map(|l| l.0)).max() else { return Ok(()) };
        for i in (0..=last).rev() {
            if !self.needs_grad[i] || matches!(self.ops[i], Op::Leaf) {
                continue;
            }
            let Some(g) = self.grads[i].take() else { continue };
            let mut bp = Backprop {
                values: &self.values,
                ops: &self.ops,
                needs_grad: &self.needs_grad,
                grads: &mut self.grads,
                pool: &mut self.pool,
                precision: self.precision,
            };
            self.ops[i].backward(&self.values[i], &g, &mut bp);
            self.pool.recycle(g);
        }
        Ok(())
    }
}

/// What an op's backward rule sees: input values and gradient accumulators.
pub(crate) struct Backprop<'g, 'a, T: Scalar> {
    values: &'g [Cow<'a, Tensor<T>>],
    ops: &'g [Op<T>],
    needs_grad: &'g [bool],
    grads: &'g mut [Option<Tensor<T>>],
    pool: &'g mut TensorPool<T>,
    precision: Precision,
}

impl<'g, 'a, T: Scalar> Backprop<'g, 'a, T> {
    pub(crate) fn value(&self, v: Var) -> &'g Tensor<T> {
        &self.values[v.0]
    }

    /// [`Graph::keep`] during the sweep.
    pub(crate) fn keep(&self, v: Var) -> Keep {
        keep_of(self.values, self.ops, v)
    }

    /// The tape's product precision.
    pub(crate) fn precision(&self) -> Precision {
        self.precision
    }

    /// Whether `v` wants a gradient; rules skip the work otherwise.
    pub(crate) fn wants(&self, v: Var) -> bool {
        self.needs_grad[v.0]
    }

    /// A tensor of stale values from the tape's pool, for a rule's
    /// intermediate result (give it back with [`Backprop::recycle`]).
    pub(crate) fn scratch(&mut self, rows: usize, cols: usize) -> Tensor<T> {
        self.pool.overwritten(rows, cols)
    }

    pub(crate) fn recycle(&mut self, t: Tensor<T>) {
        self.pool.recycle(t);
    }

    /// The gradient accumulator of `v` and whether it is new. A new one holds
    /// stale values: the caller must overwrite all of it (a product with
    /// `accumulate = !new`), which saves zeroing large gradients.
    pub(crate) fn slot_or_fresh(&mut self, v: Var) -> (&mut Tensor<T>, bool) {
        let (rows, cols) = self.values[v.0].shape();
        let fresh = self.grads[v.0].is_none();
        if fresh {
            self.grads[v.0] = Some(self.pool.overwritten(rows, cols));
        }
        (self.grads[v.0].as_mut().expect("set above"), fresh)
    }

    /// The gradient accumulator of `v` (zeros the first time), to add into.
    /// Input values stay readable meanwhile through [`Backprop::value`], whose
    /// borrow is of the tape, not of `self`.
    pub(crate) fn slot(&mut self, v: Var) -> &mut Tensor<T> {
        let (rows, cols) = self.values[v.0].shape();
        let pool = &mut *self.pool;
        self.grads[v.0].get_or_insert_with(|| pool.zeros(rows, cols))
    }
}

fn keep_of<T: Scalar>(values: &[Cow<'_, Tensor<T>>], ops: &[Op<T>], v: Var) -> Keep {
    if matches!((&values[v.0], &ops[v.0]), (Cow::Borrowed(_), Op::Leaf)) { Keep::B } else { Keep::No }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{seeded_rng, uniform};

    /// Buffers recycled from earlier passes hold stale values; results must
    /// not depend on them (poison the pool with NaN and compare).
    #[test]
    fn stale_pool_buffers_never_leak_into_results() {
        let a: Tensor<f32> = uniform(8, 5, -1.0, 1.0, &mut seeded_rng(1));
        let w: Tensor<f32> = uniform(5, 7, -1.0, 1.0, &mut seeded_rng(2));
        let b: Tensor<f32> = uniform(1, 7, -1.0, 1.0, &mut seeded_rng(3));
        let w2: Tensor<f32> = uniform(7, 7, -1.0, 1.0, &mut seeded_rng(4));
        let run = |pool: TensorPool<f32>| {
            let mut g = Graph::with_pool(pool);
            let (av, wv, bv) = (g.param(&a), g.param(&w), g.param(&b));
            let z = g.linear(av, wv, bv);
            let h = g.tanh(z);
            let w2v = g.param(&w2);
            let m = g.matmul(h, w2v);
            let y = g.mix(h, &[m, m, m, m, m, m, m]);
            let sq = g.square(y);
            let loss = g.mean(sq);
            g.backward(loss).unwrap();
            (g.value(loss).clone(), g.take_grads(&[av, wv, bv]))
        };
        let mut poisoned = TensorPool::new();
        for n in [1, 5, 7, 35, 40, 56, 64, 100] {
            poisoned.recycle(Tensor::full(1, n, f32::NAN));
        }
        let clean = run(TensorPool::new());
        let dirty = run(poisoned);
        assert_eq!(clean, dirty);
        assert!(clean.1.iter().all(Tensor::is_finite));
    }

    /// Seeding `G` at a node gives the bits of recording `sum(z * G)` and
    /// adding it to the loss, with or without a loss of its own.
    #[test]
    fn seeded_gradients_match_the_recorded_terms() {
        let x: Tensor<f32> = uniform(6, 4, -1.0, 1.0, &mut seeded_rng(5));
        let w: Tensor<f32> = uniform(4, 3, -1.0, 1.0, &mut seeded_rng(6));
        let mut seed: Tensor<f32> = uniform(6, 3, -1.0, 1.0, &mut seeded_rng(7));
        seed.data_mut()[0] = -0.0;
        for with_loss in [false, true] {
            let tape = |seeded: bool| {
                let mut g = Graph::new();
                let (xv, wv) = (g.param(&x), g.param(&w));
                let z = g.matmul(xv, wv);
                let h = g.tanh(z);
                let loss = with_loss.then(|| {
                    let sq = g.square(h);
                    g.mean(sq)
                });
                if seeded {
                    g.backward_seeded(loss, &[(z, &seed)]).unwrap();
                } else {
                    let s = g.constant(&seed);
                    let term = g.mul(z, s);
                    let mut total = g.sum(term);
                    if let Some(l) = loss {
                        total = g.add(l, total);
                    }
                    g.backward(total).unwrap();
                }
                let grads = g.take_grads(&[xv, wv]);
                grads.iter().flat_map(|t| t.data().iter().map(|v| v.to_bits())).collect::<Vec<_>>()
            };
            assert_eq!(tape(true), tape(false), "with a loss: {with_loss}");
        }
    }
}
