//! The update's two-thread paths. Each cuts a one-thread tape where its
//! twin critics branch off into separate tapes that run under
//! [`mes_nn::join`], and repeats the one-thread tape's operations in the
//! same order, so every value and gradient is bit-identical to it.
//!
//! A tape that continues another one's backward pass seeds the gradient
//! `G` that reached a cut node `z` into its sweep ([`Graph::backward_seeded`]),
//! as the extra loss term `sum(z * G)` would, without recording the term.

use mes_nn::{Graph, Mlp, Module, Network, Tensor, TensorPool, Var};

use super::tapes::value_of;
use super::{PolicyArgs, PolicyOut, entropy_of, finite};
use crate::losses::{PolicyInputs, critic_first, critic_rest, half_mse, policy_tail};
use crate::policy::{PolicyNet, Sample, sample};
use crate::{Batch, SacError};

/// `super::soft_q_of` cut in two: [`NextSample::start`], the actor's
/// sample at the next observations (run on one lane while the policy
/// tape's sample runs on the other), and [`NextSample::finish`], the two
/// target critics on two threads and the soft value.
pub(super) struct NextSample<'a> {
    g: Graph<'a>,
    s: Sample,
    sa: Var,
}

impl<'a> NextSample<'a> {
    pub(super) fn start(pool: TensorPool, actor: &'a PolicyNet, obs: &'a Tensor, args: PolicyArgs<'_>) -> Self {
        let mut g = Graph::with_pool(pool);
        let pa = g.constants(actor.params());
        let x = g.constant(obs);
        let s = sample(&mut g, actor, &pa, x, args.eps, args.log_std_bounds);
        let sa = g.concat(&[x, s.action]);
        Self { g, s, sa }
    }

    pub(super) fn finish(
        self,
        pool: &mut TensorPool,
        [pool_a, pool_b]: &mut [TensorPool; 2],
        (t1, t2): &(Mlp, Mlp),
        args: PolicyArgs<'_>,
    ) -> Tensor {
        let Self { mut g, s, sa } = self;
        let sa_value = g.value(sa);
        let (q1, q2) = mes_nn::join(|| value_of(pool_a, t1, sa_value), || value_of(pool_b, t2, sa_value));
        let (q1, q2) = (g.input(q1), g.input(q2));
        let q = g.minimum(q1, q2);
        let ent = g.scale(s.log_prob, args.alpha);
        let soft = g.sub(q, ent);
        let value = g.value(soft).clone();
        *pool = g.into_pool();
        value
    }
}

/// One critic's half of eq. 8: its loss and gradients.
fn one_critic(pool: &mut TensorPool, q: &Mlp, batch: &Batch, y: &Tensor) -> Result<(f32, Vec<Tensor>), SacError> {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let p = g.params(q.params());
    let (s, a, yv) = (g.constant(&batch.obs), g.constant(&batch.act), g.constant(y));
    let sa = g.concat(&[s, a]);
    let out = q.forward(&mut g, &p, sa);
    let loss = half_mse(&mut g, out, yv);
    let result = g.backward(loss).map(|()| (g.value(loss).item(), g.take_grads(&p)));
    *pool = g.into_pool();
    Ok(result?)
}

/// `super::critic_grads` with one tape per critic, on two threads.
pub(super) fn critic_grads(
    [pool_a, pool_b]: &mut [TensorPool; 2],
    (q1, q2): (&Mlp, &Mlp),
    batch: &Batch,
    y: &Tensor,
) -> Result<(f64, Vec<Tensor>), SacError> {
    let (r1, r2) = mes_nn::join(|| one_critic(pool_a, q1, batch, y), || one_critic(pool_b, q2, batch, y));
    let ((l1, mut grads), (l2, g2)) = (r1?, r2?);
    grads.extend(g2);
    Ok((f64::from(l1 + l2), grads))
}

/// A critic after its first layer, on its own tape: `out = rest(z)`.
struct Branch<'a> {
    g: Graph<'a>,
    z: Var,
    out: Var,
}

impl<'a> Branch<'a> {
    fn forward(pool: &mut TensorPool, q: &'a Mlp, z: &'a Tensor) -> Self {
        let mut g = Graph::with_pool(std::mem::take(pool));
        let zv = g.param(z);
        let p = g.constants(q.params());
        let out = critic_rest(&mut g, q, &p, zv);
        Self { g, z: zv, out }
    }

    /// The gradient at `z` given `d_out`, the gradient at the output.
    fn backward(mut self, pool: &mut TensorPool, d_out: Tensor) -> Result<Tensor, SacError> {
        let result =
            self.g.backward_seeded(None, &[(self.out, &d_out)]).map(|()| self.g.take_grads(&[self.z]).remove(0));
        *pool = self.g.into_pool();
        pool.recycle(d_out);
        Ok(result?)
    }
}

/// `super::policy_grads` with the critics past their first layers on two
/// threads, cut in two: [`PolicyTape::start`] records the actor's sample
/// and `sa` (it needs no critic, so it runs beside the target's sample,
/// before the critics' step), [`PolicyTape::finish`] both critics' first
/// layers, their rests on two threads and the backward pass. The actor's
/// tape holds both first layers, so the gradient reaching `sa` sums the
/// critics' parts in the one-thread order; a small tape in between turns
/// the critics' outputs into the loss and the gradients at those outputs.
/// The ops are the one-thread tape's in its order (only the leaves of the
/// critics' weights come later), so the bits are its bits.
pub(super) struct PolicyTape<'a, 't> {
    g: Graph<'a>,
    pa: Vec<Var>,
    s: Sample,
    sa: Var,
    inputs: PolicyInputs<'t, f32>,
}

impl<'a, 't> PolicyTape<'a, 't> {
    pub(super) fn start(pool: TensorPool, actor: &'a PolicyNet, batch: &'a Batch, args: PolicyArgs<'t>) -> Self {
        let mut g = Graph::with_pool(pool);
        let pa = g.params(actor.params());
        let x = g.constant(&batch.obs);
        let inputs = args.inputs(&mut g, batch);
        let s = sample(&mut g, actor, &pa, x, args.eps, args.log_std_bounds);
        let sa = g.concat(&[x, s.action]);
        Self { g, pa, s, sa, inputs }
    }

    pub(super) fn finish(
        self,
        pool: &mut TensorPool,
        [pool_a, pool_b]: &mut [TensorPool; 2],
        (q1, q2): (&'a Mlp, &'a Mlp),
        batch: &Batch,
        args: PolicyArgs<'_>,
    ) -> Result<PolicyOut, SacError> {
        let Self { mut g, pa, s, sa, inputs } = self;
        let (p1, p2) = (g.constants(q1.params()), g.constants(q2.params()));
        let (z1, z2) = (critic_first(&mut g, &p1, sa), critic_first(&mut g, &p2, sa));

        let (gz1, gz2, q_min, tail) = {
            let (zv1, zv2) = (g.value(z1), g.value(z2));
            let (b1, b2) = mes_nn::join(|| Branch::forward(pool_a, q1, zv1), || Branch::forward(pool_b, q2, zv2));
            let (d_out, q_min, tail) = loss_of_outputs(&g, &s, (b1.g.value(b1.out), b2.g.value(b2.out)), batch, args)?;
            let [d1, d2] = d_out;
            let (gz1, gz2) = mes_nn::join(|| b1.backward(pool_a, d1), || b2.backward(pool_b, d2));
            (gz1?, gz2?, q_min, tail)
        };

        let q = g.input(q_min);
        let pl = policy_tail(&mut g, &s, q, &inputs);
        let result = g.backward_seeded(Some(pl.loss), &[(z1, &gz1), (z2, &gz2)]).map(|()| g.take_grads(&pa));
        *pool = g.into_pool();
        // The gradients at z came from the branch pools: back there, or they
        // would pile up in `pool` and be missing from the branch pools.
        pool_a.recycle(gz1);
        pool_b.recycle(gz2);
        Ok(PolicyOut { grads: result?, ..tail })
    }
}

/// The policy loss from the critics' outputs `(q1, q2)`: the gradients at
/// them, `min(q1, q2)`, and the loss with its statistics (no gradients yet).
fn loss_of_outputs(
    actor_tape: &Graph<'_>,
    s: &Sample,
    (q1, q2): (&Tensor, &Tensor),
    batch: &Batch,
    args: PolicyArgs<'_>,
) -> Result<([Tensor; 2], Tensor, PolicyOut), SacError> {
    let mut m = Graph::new();
    let (o1, o2) = (m.param(q1), m.param(q2));
    let q = m.minimum(o1, o2);
    let log_prob = m.constant(actor_tape.value(s.log_prob));
    let mean_action = m.constant(actor_tape.value(s.mean_action));
    let inputs = args.inputs(&mut m, batch);
    let pl = policy_tail(&mut m, &Sample { action: mean_action, log_prob, mean_action }, q, &inputs);
    m.backward(pl.loss)?;
    let loss = finite("pi_loss", f64::from(m.value(pl.loss).item()), args.update)?;
    let [d1, d2]: [Tensor; 2] = m.take_grads(&[o1, o2]).try_into().expect("two gradients");
    let out = PolicyOut {
        loss,
        soft_v: m.value(pl.per_sample).map(|v| -v),
        entropy: entropy_of(m.value(log_prob)),
        smooth: pl.smooth.map(|sm| f64::from(m.value(sm).item())),
        grads: Vec::new(),
    };
    Ok(([d1, d2], m.value(q).clone(), out))
}
