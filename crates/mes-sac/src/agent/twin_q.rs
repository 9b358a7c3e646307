//! The twin-Q update on two threads. The one-thread order (target, critic
//! step, policy, actor step) leaves the helper lane idle while the main
//! lane samples the actor twice; the policy's sample needs no critic, so
//! it is recorded on one lane while the target's runs on the other, and
//! the policy tape is finished after the critics' step. Every tape repeats
//! the one-thread tapes' operations in their order: the same bits.

use super::split::{self, NextSample, PolicyTape};
use super::tapes::bootstrap;
use super::{PolicyArgs, Sac, give_back, step_critics};
use crate::{Batch, SacError, UpdateStats};
use mes_nn::{Module, Tensor};

impl Sac {
    /// The twin-Q part of [`Sac::update`] (critics, actor) on two threads;
    /// `args` samples the policy at `batch.obs`, `eps_next` at `batch.next_obs`.
    pub(super) fn twin_q_on_two_lanes(
        &mut self,
        batch: &Batch,
        (args, eps_next): (PolicyArgs<'_>, &Tensor),
        frozen: bool,
        stats: &mut UpdateStats,
    ) -> Result<(), SacError> {
        let next_args = PolicyArgs { eps: eps_next, ..args };
        let Sac { actor, q1, q2, q_targets, q_opt, pool, next_pool, side, updates, config, .. } = self;
        let targets = q_targets.as_ref().expect("twin-Q variant");
        let (policy_pool, target_pool) = (std::mem::take(pool), std::mem::take(next_pool));
        let actor = &*actor;
        let (next, tape) = mes_nn::join(
            || NextSample::start(target_pool, actor, &batch.next_obs, next_args),
            || PolicyTape::start(policy_pool, actor, batch, args),
        );
        let next_value = next.finish(next_pool, side, targets, next_args);
        let y = bootstrap(batch, config.gamma as f32, &next_value);
        let critic = split::critic_grads(side, (q1, q2), batch, &y);
        let (loss, mut grads) = step_critics((q1, q2), q_opt, critic, *updates, None)?;
        stats.q_loss = loss;
        // Q1's gradients came from the first side tape, Q2's from the second.
        let q2_grads = grads.split_off(q1.params().len());
        give_back(&mut side[0], grads);
        give_back(&mut side[1], q2_grads);
        let mut out = tape.finish(pool, side, (q1, q2), batch, args)?;
        stats.pi_loss = out.record(stats);
        if !frozen {
            self.expert_gradients(&mut out.grads);
            self.actor_opt.step(self.actor.params_mut(), &out.grads)?;
        }
        give_back(&mut self.pool, out.grads);
        Ok(())
    }
}
