//! The three SAC losses on the tape, generic over the element type so the
//! tests can check their gradients against finite differences in f64.

use mes_nn::{Activation, Graph, Linear, Mlp, Network, Scalar, Tensor, Var};

use crate::policy::{Sample, sample};

/// `Q1(s, a), Q2(s, a)` with `sa = [s, a]`.
pub fn twin_q<T: Scalar>(
    g: &mut Graph<'_, T>,
    (q1, q2): (&Mlp<T>, &Mlp<T>),
    (p1, p2): (&[Var], &[Var]),
    sa: Var,
) -> (Var, Var) {
    (q1.forward(g, p1, sa), q2.forward(g, p2, sa))
}

/// A critic's first layer `sa W1 + b1`, before its activation: with
/// [`critic_rest`] it is [`Mlp::forward`], op for op, split where the twin
/// critics of the policy loss can run on two threads.
pub fn critic_first<T: Scalar>(g: &mut Graph<'_, T>, p: &[Var], sa: Var) -> Var {
    Linear::forward(g, p[0], p[1], sa)
}

/// The rest of [`Mlp::forward`] after [`critic_first`]: the first activation
/// and every later layer.
pub fn critic_rest<T: Scalar>(g: &mut Graph<'_, T>, q: &Mlp<T>, p: &[Var], z: Var) -> Var {
    // A batch renorm precedes the first map, which critic_first leaves out;
    // CrossQ's update never splits its critics this way.
    assert!(q.config().norm != mes_nn::Norm::BatchRenorm, "critic_first/critic_rest: a batch-renormed critic");
    if !q.norms().is_empty() {
        // A normed critic: its norm sits between each map and activation.
        let mut h = q.after_linear(g, p, 0, z);
        for l in 1..q.layers().len() {
            let z = Linear::forward(g, p[2 * l], p[2 * l + 1], h);
            h = q.after_linear(g, p, l, z);
        }
        return h;
    }
    let mut h = activate(g, q.activation(0), z);
    for l in 1..q.layers().len() {
        let z = Linear::forward(g, p[2 * l], p[2 * l + 1], h);
        h = activate(g, q.activation(l), z);
    }
    h
}

fn activate<T: Scalar>(g: &mut Graph<'_, T>, act: Activation, x: Var) -> Var {
    match act {
        Activation::Identity => x,
        Activation::Relu => g.relu(x),
        Activation::Tanh => g.tanh(x),
    }
}

/// `0.5 mean((x - target)^2)`.
pub(crate) fn half_mse<T: Scalar>(g: &mut Graph<'_, T>, x: Var, target: Var) -> Var {
    let d = g.sub(x, target);
    let sq = g.square(d);
    let m = g.mean(sq);
    g.scale(m, T::from_f64(0.5))
}

/// Eq. 8 for both critics: `sum_j 0.5 mean((Q_j(s, a) - y)^2)`.
pub fn critic_loss<T: Scalar>(
    g: &mut Graph<'_, T>,
    qs: (&Mlp<T>, &Mlp<T>),
    ps: (&[Var], &[Var]),
    obs: Var,
    act: Var,
    y: Var,
) -> Var {
    let sa = g.concat(&[obs, act]);
    let (q1, q2) = twin_q(g, qs, ps, sa);
    let (l1, l2) = (half_mse(g, q1, y), half_mse(g, q2, y));
    g.add(l1, l2)
}

/// Eq. 9: `0.5 mean((V(s) - target)^2)` with `target = min Q - alpha log pi`.
pub fn value_loss<T: Scalar>(g: &mut Graph<'_, T>, v: &Mlp<T>, p: &[Var], obs: Var, target: Var) -> Var {
    let out = v.forward(g, p, obs);
    half_mse(g, out, target)
}

/// The policy loss and what the update logs from it.
#[derive(Clone, Copy, Debug)]
pub struct PolicyLoss {
    pub loss: Var,
    /// `log pi(a|s)` of the samples, `B x 1`.
    pub log_prob: Var,
    /// `alpha log pi - min Q` per sample, `B x 1` (minus the soft value).
    pub per_sample: Var,
    /// `mean ||mu(s) - q||_2`, when the smoothness term is on.
    pub smooth: Option<Var>,
}

/// Inputs of [`policy_loss`] besides the networks.
#[derive(Clone, Copy, Debug)]
pub struct PolicyInputs<'t, T> {
    pub eps: &'t Tensor<T>,
    pub alpha: T,
    /// lambda of eq. 5; 0 turns the smoothness term off.
    pub smoothness: T,
    /// Measured joint positions in action units (`B x dim(A)`), for eq. 5.
    pub joint_pos: Option<Var>,
    pub log_std_bounds: (T, T),
    /// Weight of the behaviour term (beyond the paper, as TD3+BC); 0 turns it off.
    pub bc_weight: T,
    /// The batch's stored actions (`B x dim(A)`), for the behaviour term.
    pub bc_action: Option<Var>,
}

/// Eq. 6 with eq. 5: `mean(alpha log pi(a|s) - min_j Q_j(s, a)) + lambda mean ||mu(s) - q||_2`,
/// `a = tanh(mu + sigma eps)` reparametrised so the gradient reaches the actor;
/// with `bc_weight > 0` also the behaviour term `bc_weight mean (tanh(mu) - a_stored)^2`
/// (TD3+BC's, with a fixed weight so the loss stays differentiable as written).
pub fn policy_loss<T: Scalar, N: Network<T> + ?Sized>(
    g: &mut Graph<'_, T>,
    (actor, pa): (&N, &[Var]),
    qs: (&Mlp<T>, &Mlp<T>),
    ps: (&[Var], &[Var]),
    obs: Var,
    inputs: PolicyInputs<'_, T>,
) -> PolicyLoss {
    let s = sample(g, actor, pa, obs, inputs.eps, inputs.log_std_bounds);
    let sa = g.concat(&[obs, s.action]);
    let (q1, q2) = twin_q(g, qs, ps, sa);
    let q = g.minimum(q1, q2);
    policy_tail(g, &s, q, &inputs)
}

/// [`policy_loss`] after `q = min_j Q_j(s, a)`: the entropy term, the mean
/// and the smoothness term.
pub(crate) fn policy_tail<T: Scalar>(
    g: &mut Graph<'_, T>,
    s: &Sample,
    q: Var,
    inputs: &PolicyInputs<'_, T>,
) -> PolicyLoss {
    let ent = g.scale(s.log_prob, inputs.alpha);
    let per_sample = g.sub(ent, q);
    let mut loss = g.mean(per_sample);
    let mut smooth = None;
    if let Some(qpos) = inputs.joint_pos.filter(|_| inputs.smoothness > T::ZERO) {
        let diff = g.sub(s.mean_action, qpos);
        let sq = g.square(diff);
        let ss = g.sum_rows(sq);
        // The norm's gradient is undefined at 0; a tiny shift keeps it finite.
        let ss = g.add_scalar(ss, T::from_f64(1e-8));
        let norm = g.sqrt(ss);
        let mean = g.mean(norm);
        smooth = Some(mean);
        let weighted = g.scale(mean, inputs.smoothness);
        loss = g.add(loss, weighted);
    }
    if let Some(stored) = inputs.bc_action.filter(|_| inputs.bc_weight > T::ZERO) {
        let diff = g.sub(s.mean_action, stored);
        let sq = g.square(diff);
        let mse = g.mean(sq);
        let weighted = g.scale(mse, inputs.bc_weight);
        loss = g.add(loss, weighted);
    }
    PolicyLoss { loss, log_prob: s.log_prob, per_sample, smooth }
}
