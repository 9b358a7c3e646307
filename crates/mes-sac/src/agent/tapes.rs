//! The one-thread tapes of [`super::Sac::update`]: the critics' target,
//! the critics' and the actor's gradients, the V step. `split.rs` holds
//! their two-thread forms, which give the same bits.

use mes_nn::{Adam, Graph, Mlp, Module, Network, Tensor, TensorPool, Var};

use super::{finite, give_back};
use crate::UpdateStats;
use crate::losses::{PolicyInputs, critic_loss, policy_loss, twin_q, value_loss};
use crate::policy::{PolicyNet, sample};
use crate::{Batch, SacError};

/// What the policy loss needs besides the networks and the batch.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PolicyArgs<'t> {
    pub eps: &'t Tensor,
    pub alpha: f32,
    pub smoothness: f32,
    pub log_std_bounds: (f32, f32),
    pub bc_weight: f32,
    /// The update's number, for errors.
    pub update: u64,
}

impl<'t> PolicyArgs<'t> {
    /// The loss inputs, with the joint positions when the batch has them
    /// and the stored actions when the behaviour term is on.
    pub(crate) fn inputs<'a>(&self, g: &mut Graph<'a>, batch: &'a Batch) -> PolicyInputs<'t, f32> {
        PolicyInputs {
            eps: self.eps,
            alpha: self.alpha,
            smoothness: self.smoothness,
            joint_pos: joint_pos_of(g, batch, self.eps.cols()),
            log_std_bounds: self.log_std_bounds,
            bc_weight: self.bc_weight,
            bc_action: (self.bc_weight > 0.0).then(|| g.constant(&batch.act)),
        }
    }
}

/// The policy loss of eq. 6 with the smoothness term of eq. 5, evaluated.
#[derive(Debug)]
pub(crate) struct PolicyOut {
    pub loss: f64,
    /// The soft value `min Q - alpha log pi` of the samples (V's target).
    pub soft_v: Tensor,
    /// `-mean log pi(a|s)`.
    pub entropy: f64,
    pub smooth: Option<f64>,
    /// The actor's gradients.
    pub grads: Vec<Tensor>,
}

impl PolicyOut {
    /// Writes the entropy and smoothness into `stats`; returns the loss.
    pub(super) fn record(&self, stats: &mut UpdateStats) -> f64 {
        stats.entropy = self.entropy;
        if let Some(sm) = self.smooth {
            stats.smooth_loss = sm;
        }
        self.loss
    }
}

/// `-mean log pi` of a `B x 1` column.
pub(crate) fn entropy_of(log_prob: &Tensor) -> f64 {
    -log_prob.data().iter().map(|&v| f64::from(v)).sum::<f64>() / log_prob.len() as f64
}

/// The joint positions as a tape input when the batch has them (eq. 5).
fn joint_pos_of<'a>(g: &mut Graph<'a>, batch: &'a Batch, act_dim: usize) -> Option<Var> {
    (batch.joint_pos.cols() == act_dim).then(|| g.constant(&batch.joint_pos))
}

/// `y = r + gamma (1 - done) V'(s')`.
pub(super) fn bootstrap(batch: &Batch, gamma: f32, next_value: &Tensor) -> Tensor {
    Tensor::from_fn(batch.obs.rows(), 1, |r, _| {
        batch.reward.get(r, 0) + gamma * (1.0 - batch.done.get(r, 0)) * next_value.get(r, 0)
    })
}

/// The gradients of twin-Q regression towards `y` (eq. 8) and its loss, on one tape.
pub(super) fn critic_grads(
    pool: &mut TensorPool,
    (q1, q2): (&Mlp, &Mlp),
    batch: &Batch,
    y: &Tensor,
) -> Result<(f64, Vec<Tensor>), SacError> {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let (p1, p2) = (g.params(q1.params()), g.params(q2.params()));
    let (s, a, yv) = (g.constant(&batch.obs), g.constant(&batch.act), g.constant(y));
    let loss = critic_loss(&mut g, (q1, q2), (&p1, &p2), s, a, yv);
    let out = g.backward(loss).map(|()| {
        let all: Vec<Var> = p1.iter().chain(&p2).copied().collect();
        (f64::from(g.value(loss).item()), g.take_grads(&all))
    });
    *pool = g.into_pool();
    out.map_err(SacError::from)
}

/// V regression towards `min Q(s, a~pi) - alpha log pi` (eq. 9); returns the loss.
/// `record`, when given, receives the gradients before the step.
pub(super) fn value_step(
    pool: &mut TensorPool,
    (v, opt): (&mut Mlp, &mut Adam),
    obs: &Tensor,
    target: &Tensor,
    update: u64,
    record: Option<&mut Vec<Tensor>>,
) -> Result<f64, SacError> {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let p = g.params(v.params());
    let (x, t) = (g.constant(obs), g.constant(target));
    let loss_var = value_loss(&mut g, v, &p, x, t);
    g.backward(loss_var)?;
    let loss = f64::from(g.value(loss_var).item());
    let grads = g.take_grads(&p);
    *pool = g.into_pool();
    finite("v_loss", loss, update)?;
    if let Some(r) = record {
        r.clone_from(&grads);
    }
    opt.step(v.params_mut(), &grads)?;
    give_back(pool, grads);
    Ok(loss)
}

/// The policy loss and the actor's gradients, on one tape.
pub(super) fn policy_grads(
    pool: &mut TensorPool,
    actor: &PolicyNet,
    (q1, q2): (&Mlp, &Mlp),
    batch: &Batch,
    args: PolicyArgs<'_>,
) -> Result<PolicyOut, SacError> {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let pa = g.params(actor.params());
    let x = g.constant(&batch.obs);
    let (p1, p2) = (g.constants(q1.params()), g.constants(q2.params()));
    let inputs = args.inputs(&mut g, batch);
    let pl = policy_loss(&mut g, (actor, &pa), (q1, q2), (&p1, &p2), x, inputs);
    let out = g.backward(pl.loss).map_err(SacError::from).and_then(|()| {
        let loss = finite("pi_loss", f64::from(g.value(pl.loss).item()), args.update)?;
        Ok(PolicyOut {
            loss,
            soft_v: g.value(pl.per_sample).map(|v| -v),
            entropy: entropy_of(g.value(pl.log_prob)),
            smooth: pl.smooth.map(|sm| f64::from(g.value(sm).item())),
            grads: g.take_grads(&pa),
        })
    });
    *pool = g.into_pool();
    out
}

/// `net(x)` of a frozen network on its own tape: `V(obs)`, or a target
/// critic's `Q(s, a)`.
pub(super) fn value_of(pool: &mut TensorPool, v: &Mlp, obs: &Tensor) -> Tensor {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let p = g.constants(v.params());
    let x = g.constant(obs);
    let out = v.forward(&mut g, &p, x);
    let value = g.value(out).clone();
    *pool = g.into_pool();
    value
}

/// `min_j Q'_j(s', a') - alpha log pi(a'|s')` with `a' ~ pi(s')` (twin-Q target).
pub(super) fn soft_q_of(
    pool: &mut TensorPool,
    actor: &PolicyNet,
    (t1, t2): &(Mlp, Mlp),
    obs: &Tensor,
    args: PolicyArgs<'_>,
) -> Tensor {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let pa = g.constants(actor.params());
    let x = g.constant(obs);
    let s = sample(&mut g, actor, &pa, x, args.eps, args.log_std_bounds);
    let sa = g.concat(&[x, s.action]);
    let (p1, p2) = (g.constants(t1.params()), g.constants(t2.params()));
    let (q1, q2) = twin_q(&mut g, (t1, t2), (&p1, &p2), sa);
    let q = g.minimum(q1, q2);
    let ent = g.scale(s.log_prob, args.alpha);
    let soft = g.sub(q, ent);
    let value = g.value(soft).clone();
    *pool = g.into_pool();
    value
}
