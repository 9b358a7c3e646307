//! The CrossQ critic step (Bhatt, Palenicek et al., ICLR 2024), beyond the
//! paper: batch-renormed twin critics, no target networks. `(s, a)` and
//! `(s', a' ~ pi(s'))` go through each critic as one joint batch in
//! training mode, so both halves share the normalisation statistics; the
//! second half's output, held constant, is the bootstrap target of the
//! first. The actor then sees the stepped critics in evaluation mode
//! (running statistics), as the policy loss's plain forward does.
//!
//! One lane only: the joint batch is one product per layer already.

use mes_nn::{Graph, Mlp, Module, Tensor, TensorPool, Var};

use super::{PolicyArgs, Sac, give_back, step_critics};
use crate::policy::{PolicyNet, sample};
use crate::{Batch, SacError, UpdateTrace};

/// What [`critic_tape`] keeps of one critic's joint forward.
struct JointForward {
    loss: f64,
    grads: Vec<Tensor>,
    stats: Vec<(Vec<f32>, Vec<f32>)>,
}

impl Sac {
    /// The critics' step of a CrossQ update; returns the critic loss.
    pub(super) fn crossq_critic_step(
        &mut self,
        batch: &Batch,
        next_args: PolicyArgs<'_>,
        trace: Option<&mut UpdateTrace>,
    ) -> Result<f64, SacError> {
        let b = batch.obs.rows();
        let (next_act, next_log_prob) = next_sample(&mut self.pool, &self.actor, &batch.next_obs, next_args);
        let width = self.obs_dim + self.act_dim;
        let joint = Tensor::from_fn(2 * b, width, |r, c| {
            let (obs, act, row) = if r < b { (&batch.obs, &batch.act, r) } else { (&batch.next_obs, &next_act, r - b) };
            if c < self.obs_dim { obs.get(row, c) } else { act.get(row, c - self.obs_dim) }
        });
        let correct = self.updates >= self.config.renorm_warmup_updates;
        let (gamma, alpha) = (self.config.gamma as f32, next_args.alpha);
        let momentum = self.config.renorm_momentum as f32;
        let [side_a, side_b] = &mut self.side;
        let (mut g1, mut g2) = (Graph::with_pool(std::mem::take(side_a)), Graph::with_pool(std::mem::take(side_b)));
        let f1 = JointTape::forward(&mut g1, &self.q1, &joint, correct);
        let f2 = JointTape::forward(&mut g2, &self.q2, &joint, correct);
        // y = r + gamma (1 - done) (min_j Q_j(s', a') - alpha log pi(a'|s')), held constant.
        let (n1, n2) = (g1.value(f1.out), g2.value(f2.out));
        let y = Tensor::from_fn(b, 1, |r, _| {
            let next = n1.get(b + r, 0).min(n2.get(b + r, 0)) - alpha * next_log_prob.get(r, 0);
            batch.reward.get(r, 0) + gamma * (1.0 - batch.done.get(r, 0)) * next
        });
        let j1 = f1.finish(&mut g1, &y, self.updates);
        let j2 = f2.finish(&mut g2, &y, self.updates);
        *side_a = g1.into_pool();
        *side_b = g2.into_pool();
        let (j1, j2) = (j1?, j2?);
        let mut trace = trace;
        if let Some(t) = trace.as_deref_mut() {
            t.q_target = y;
        }
        self.q1.absorb_batch_stats(&j1.stats, momentum);
        self.q2.absorb_batch_stats(&j2.stats, momentum);
        let n_q1 = j1.grads.len();
        let grads: Vec<Tensor> = j1.grads.into_iter().chain(j2.grads).collect();
        let (loss, mut grads) = step_critics(
            (&mut self.q1, &mut self.q2),
            &mut self.q_opt,
            Ok((j1.loss + j2.loss, grads)),
            self.updates,
            trace,
        )?;
        let q2_grads = grads.split_off(n_q1);
        give_back(&mut self.side[0], grads);
        give_back(&mut self.side[1], q2_grads);
        Ok(loss)
    }
}

/// `a' ~ pi(s')` and `log pi(a'|s')`, without gradients.
fn next_sample(pool: &mut TensorPool, actor: &PolicyNet, obs: &Tensor, args: PolicyArgs<'_>) -> (Tensor, Tensor) {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let pa = g.constants(actor.params());
    let x = g.constant(obs);
    let s = sample(&mut g, actor, &pa, x, args.eps, args.log_std_bounds);
    let out = (g.value(s.action).clone(), g.value(s.log_prob).clone());
    *pool = g.into_pool();
    out
}

/// One critic's joint forward, then its loss on the first half.
struct JointTape {
    params: Vec<Var>,
    nodes: Vec<Var>,
    out: Var,
}

impl JointTape {
    fn forward<'a>(g: &mut Graph<'a>, q: &'a Mlp, joint: &'a Tensor, correct: bool) -> Self {
        let params = g.params(q.params());
        let z = g.constant(joint);
        let (out, nodes) = q.forward_train(g, &params, z, correct);
        Self { params, nodes, out }
    }

    /// `0.5 mean((Q(s, a) - y)^2)` over the first half (eq. 8); its
    /// gradients reach the second half's rows through the shared
    /// statistics, as in CrossQ.
    fn finish(self, g: &mut Graph<'_>, y: &Tensor, update: u64) -> Result<JointForward, SacError> {
        let b = y.rows();
        let target = Tensor::from_fn(2 * b, 1, |r, _| if r < b { y.get(r, 0) } else { 0.0 });
        let mask = Tensor::from_fn(2 * b, 1, |r, _| if r < b { 1.0 } else { 0.0 });
        let (t, m) = (g.input(target), g.input(mask));
        let diff = g.sub(self.out, t);
        let masked = g.mul(diff, m);
        let sq = g.mul(masked, masked);
        let sum = g.sum(sq);
        let loss = g.scale(sum, 0.5 / b as f32);
        g.backward(loss)?;
        let value = super::finite("q_loss", f64::from(g.value(loss).item()), update)?;
        let stats = Mlp::batch_stats(g, &self.nodes);
        Ok(JointForward { loss: value, grads: g.take_grads(&self.params), stats })
    }
}
