//! The SAC agent: networks, optimisers, temperature, and one gradient update.

use std::sync::Once;

use mes_nn::{
    Activation, Adam, AdamConfig, Mlp, MlpConfig, Module, Network, Precision, Rng, Tensor, TensorPool, polyak_update,
};
use rand_distr::{Distribution, StandardNormal};

mod crossq;
mod split;
mod tapes;
mod twin_q;

use crate::policy::{PolicyNet, PolicyWorkspace, forward_one};
use crate::replay::Batch;
use crate::{SacConfig, SacError, Variant};
pub(crate) use tapes::{PolicyArgs, PolicyOut, entropy_of};
use tapes::{bootstrap, critic_grads, policy_grads, soft_q_of, value_of, value_step};

/// Losses and statistics of one update, for the log.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub q_loss: f64,
    pub v_loss: f64,
    pub pi_loss: f64,
    pub alpha: f64,
    /// `-mean log pi(a|s)` of the batch's policy samples.
    pub entropy: f64,
    pub smooth_loss: f64,
}

/// What [`Sac::update_with_noise`] records of one update when asked: the
/// critics' target and the gradients each optimiser stepped with (before
/// its optional clipping), in the networks' `params()` order.
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateTrace {
    /// `y = r + gamma (1 - done) V'(s')`, `B x 1`, the critics' regression
    /// target (V' the target V, or the twin-Q variant's soft target Q).
    pub q_target: Tensor,
    /// `Q1`'s gradients, then `Q2`'s.
    pub critic_grads: Vec<Tensor>,
    /// The actor's; left as they were while `critic_warmup_updates` freeze it.
    pub actor_grads: Vec<Tensor>,
    /// V's (the paper's variant only).
    pub value_grads: Vec<Tensor>,
    /// The temperature loss's gradient in `log(alpha)`, `mean log pi + H`
    /// negated; `None` while frozen.
    pub log_alpha_grad: Option<f32>,
}

impl Default for UpdateTrace {
    fn default() -> Self {
        Self {
            q_target: Tensor::zeros(0, 0),
            critic_grads: Vec::new(),
            actor_grads: Vec::new(),
            value_grads: Vec::new(),
            log_alpha_grad: None,
        }
    }
}

/// Networks of SAC. Invariant: `v`/`v_target` exist iff the variant is
/// `ValueNet`; `q1_target`/`q2_target` iff it is `TwinQ` (`CrossQ` has neither:
/// its critics are batch-renormed and bootstrap from themselves).
#[derive(Clone, Debug)]
pub struct Sac {
    pub(crate) config: SacConfig,
    pub(crate) obs_dim: usize,
    pub(crate) act_dim: usize,
    pub(crate) actor: PolicyNet,
    pub(crate) q1: Mlp,
    pub(crate) q2: Mlp,
    pub(crate) v: Option<(Mlp, Mlp)>,
    pub(crate) q_targets: Option<(Mlp, Mlp)>,
    pub(crate) actor_opt: Adam,
    pub(crate) q_opt: Adam,
    pub(crate) v_opt: Option<Adam>,
    pub(crate) log_alpha: Tensor,
    pub(crate) alpha_opt: Adam,
    pub(crate) updates: u64,
    /// Above 1: [`Sac::update`] runs independent parts on two threads.
    /// Read from [`mes_nn::threads`] when the agent is made, so a later
    /// [`mes_nn::set_threads`] elsewhere does not change a running agent.
    pub(crate) threads: usize,
    pool: TensorPool,
    /// Buffers of the two-thread update's target tape, which lives beside
    /// the policy tape (see `twin_q.rs`).
    next_pool: TensorPool,
    /// Buffers of the tapes that run beside the main one.
    side: [TensorPool; 2],
    ws: PolicyWorkspace,
    raw: Vec<f32>,
    /// The experts' weights when a MELA or MoE actor was set: what
    /// `expert_anchor` pulls them back to.
    expert_anchor: Vec<Tensor>,
}

/// How many of a MELA or MoE actor's parameter tensors are the gate's
/// (they come first); `None` for an MLP.
fn gate_param_count(actor: &PolicyNet) -> Option<usize> {
    match actor {
        PolicyNet::Mela(n) => Some(n.gate().params().len()),
        PolicyNet::Moe(n) => Some(n.gate().params().len()),
        PolicyNet::Mlp(_) => None,
    }
}

fn mlp_config(config: &SacConfig, input: usize, output: usize) -> MlpConfig {
    let mut sizes = vec![input];
    sizes.extend(&config.hidden);
    sizes.push(output);
    let norm = if config.variant == Variant::CrossQ { mes_nn::Norm::BatchRenorm } else { config.critic_norm };
    MlpConfig { sizes, hidden: Activation::Relu, output: Activation::Identity, norm }
}

fn normal(rows: usize, cols: usize, rng: &mut Rng) -> Tensor {
    Tensor::from_fn(rows, cols, |_, _| StandardNormal.sample(rng))
}

fn finite(what: &str, value: f64, update: u64) -> Result<f64, SacError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(SacError::NonFinite { what: what.into(), epoch: 0, update, value: value.to_string() })
    }
}

impl Sac {
    /// Seeded networks for an env with these observation and action widths.
    pub fn new(config: SacConfig, obs_dim: usize, act_dim: usize, rng: &mut Rng) -> Result<Self, SacError> {
        config.validate()?;
        if config.precision == Precision::Bf16 {
            static SAID: Once = Once::new();
            SAID.call_once(|| match mes_nn::bf16_path() {
                mes_nn::Bf16Path::F32 => eprintln!(
                    "sac.precision = \"bf16\": no bf16 products on this machine (or {}=f32), so the run is f32, bit for bit",
                    mes_nn::BF16_PATH_VAR
                ),
                path => eprintln!("sac.precision = \"bf16\": products on {path}"),
            });
        }
        let actor = PolicyNet::new(&config, obs_dim, act_dim, rng)?;
        let q1 = Mlp::new(mlp_config(&config, obs_dim + act_dim, 1), rng)?;
        let q2 = Mlp::new(mlp_config(&config, obs_dim + act_dim, 1), rng)?;
        let v = match config.variant {
            Variant::ValueNet => {
                let v = Mlp::new(mlp_config(&config, obs_dim, 1), rng)?;
                Some((v.clone(), v))
            }
            Variant::TwinQ | Variant::CrossQ => None,
        };
        let q_targets = (config.variant == Variant::TwinQ).then(|| (q1.clone(), q2.clone()));
        let adam = AdamConfig { lr: config.lr, max_grad_norm: config.max_grad_norm, ..AdamConfig::default() };
        let actor_adam = AdamConfig { lr: config.actor_lr.unwrap_or(config.lr), ..adam.clone() };
        let actor_opt = Adam::new(actor_adam, &actor.params())?;
        let q_params: Vec<&Tensor> = q1.params().into_iter().chain(q2.params()).collect();
        let q_opt = Adam::new(adam.clone(), &q_params)?;
        let v_opt = v.as_ref().map(|(v, _)| Adam::new(adam.clone(), &v.params())).transpose()?;
        let log_alpha = Tensor::scalar(config.init_alpha.ln() as f32);
        let alpha_opt = Adam::new(AdamConfig { max_grad_norm: None, ..adam }, &[&log_alpha])?;
        let ws = PolicyWorkspace::new(&actor);
        let raw = vec![0.0; 2 * act_dim];
        Ok(Self {
            config,
            obs_dim,
            act_dim,
            actor,
            q1,
            q2,
            v,
            q_targets,
            actor_opt,
            q_opt,
            v_opt,
            log_alpha,
            alpha_opt,
            updates: 0,
            threads: mes_nn::threads(),
            pool: TensorPool::new(),
            next_pool: TensorPool::new(),
            side: [TensorPool::new(), TensorPool::new()],
            ws,
            raw,
            expert_anchor: Vec::new(),
        })
    }

    pub fn config(&self) -> &SacConfig {
        &self.config
    }

    /// Replaces the actor before the first update (MES stage 2, see
    /// [`crate::synthesise`]); its optimiser starts afresh. The actor must
    /// be of `config.actor`'s kind and map the observation to `2 dim(A)`.
    pub fn set_actor(&mut self, actor: PolicyNet) -> Result<(), SacError> {
        let field = |reason: String| SacError::Config {
            field: "sac.actor".into(),
            value: format!("{:?}", self.config.actor),
            reason,
        };
        if self.updates > 0 {
            return Err(field(format!(
                "the actor can only be replaced before training ({} updates done)",
                self.updates
            )));
        }
        let experts = match &actor {
            PolicyNet::Mlp(_) => None,
            PolicyNet::Mela(n) => Some(n.experts().len()),
            PolicyNet::Moe(n) => Some(n.experts().len()),
        };
        let kind_matches = match (&actor, self.config.actor) {
            (PolicyNet::Mlp(_), crate::ActorKind::Mlp) => true,
            (PolicyNet::Mela(_), crate::ActorKind::Mela { experts: n }) => experts == Some(n),
            (PolicyNet::Moe(m), crate::ActorKind::Moe { experts: n, blend }) => {
                experts == Some(n) && m.blend() == blend
            }
            _ => false,
        };
        if !kind_matches {
            let with = experts.map_or(String::new(), |n| format!(" with {n} experts"));
            return Err(field(format!("the given actor is `{}`{with}", actor.kind())));
        }
        if actor.input_dim() != self.obs_dim || actor.output_dim() != 2 * self.act_dim {
            return Err(SacError::Env(format!(
                "the actor maps {} inputs to {} outputs; the env needs {} to {} (mean and log-std per action)",
                actor.input_dim(),
                actor.output_dim(),
                self.obs_dim,
                2 * self.act_dim
            )));
        }
        let adam = self.actor_opt.config().clone();
        self.actor_opt = Adam::new(adam, &actor.params())?;
        self.ws = PolicyWorkspace::new(&actor);
        let gate = gate_param_count(&actor);
        self.expert_anchor = gate.map_or_else(Vec::new, |n| actor.params().into_iter().skip(n).cloned().collect());
        self.actor = actor;
        Ok(())
    }

    pub fn actor(&self) -> &PolicyNet {
        &self.actor
    }

    /// The V network of the paper's variant (`None` for twin-Q).
    /// Replaces the twin critics (and, in the V-network variant, V when
    /// given) before the first update, e.g. with an expert's grown to the
    /// stage-2 input (eq. 16); targets become copies and the critics'
    /// optimisers start afresh. Shapes must be the agent's own.
    pub fn init_critics(&mut self, q1: Mlp, q2: Mlp, v: Option<Mlp>) -> Result<(), SacError> {
        let bad = |what: &str, got: &Mlp, want: &Mlp| SacError::Config {
            field: "stage2.critics_from".into(),
            value: format!("{:?}", got.config().sizes),
            reason: format!("the {what} must have the agent's sizes {:?}", want.config().sizes),
        };
        if self.updates > 0 {
            return Err(SacError::Config {
                field: "stage2.critics_from".into(),
                value: String::new(),
                reason: format!("critics can only be replaced before training ({} updates done)", self.updates),
            });
        }
        for (what, got, want) in [("first Q", &q1, &self.q1), ("second Q", &q2, &self.q2)] {
            if got.config() != want.config() {
                return Err(bad(what, got, want));
            }
        }
        if let (Some(v), Some((own, _))) = (&v, &self.v)
            && v.config() != own.config()
        {
            return Err(bad("V", v, own));
        }
        let adam = self.q_opt.config().clone();
        let q_params: Vec<&Tensor> = q1.params().into_iter().chain(q2.params()).collect();
        self.q_opt = Adam::new(adam.clone(), &q_params)?;
        if let Some(targets) = &mut self.q_targets {
            *targets = (q1.clone(), q2.clone());
        }
        (self.q1, self.q2) = (q1, q2);
        if let (Some(v), Some(own)) = (v, &mut self.v) {
            self.v_opt = Some(Adam::new(adam, &v.params())?);
            *own = (v.clone(), v);
        }
        Ok(())
    }

    pub fn value_net(&self) -> Option<&Mlp> {
        self.v.as_ref().map(|(v, _)| v)
    }

    /// The twin critics `Q1`, `Q2`.
    pub fn critics(&self) -> (&Mlp, &Mlp) {
        (&self.q1, &self.q2)
    }

    /// The twin target critics of the twin-Q variant (`None` for the V net).
    pub fn critic_targets(&self) -> Option<(&Mlp, &Mlp)> {
        self.q_targets.as_ref().map(|(t1, t2)| (t1, t2))
    }

    /// The Polyak-averaged target V of the paper's variant (`None` for twin-Q).
    pub fn value_target(&self) -> Option<&Mlp> {
        self.v.as_ref().map(|(_, t)| t)
    }

    pub fn alpha(&self) -> f64 {
        f64::from(self.log_alpha.item()).exp()
    }

    /// `log(alpha)`, the parameter the temperature's Adam steps.
    pub fn log_alpha(&self) -> f32 {
        self.log_alpha.item()
    }

    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Threads of [`Sac::update`] (1, or 2 and more: two-way task parallelism).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Sets the threads of [`Sac::update`]; results do not depend on it.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    fn target_entropy(&self) -> f64 {
        self.config.target_entropy.unwrap_or(-(self.act_dim as f64))
    }

    fn log_std_bounds(&self) -> (f32, f32) {
        (self.config.log_std_min as f32, self.config.log_std_max as f32)
    }

    /// An action in `[-1, 1]` for one observation: `tanh(mu)` when
    /// `deterministic`, else a sample drawn with `rng`. Does not allocate.
    pub fn act(&mut self, obs: &[f32], deterministic: bool, rng: &mut Rng, out: &mut [f32]) {
        forward_one(&self.actor, obs, &mut self.ws, &mut self.raw);
        let d = self.act_dim;
        let (lo, hi) = self.log_std_bounds();
        for j in 0..d {
            let mu = self.raw[j];
            out[j] = if deterministic {
                mu.tanh()
            } else {
                let std = self.raw[d + j].clamp(lo, hi).exp();
                let eps: f32 = StandardNormal.sample(rng);
                (mu + std * eps).tanh()
            };
        }
    }

    /// With `freeze_experts`, and for the first `gate_first_updates` actor
    /// updates, zeroes the gradients of a MELA or MoE actor's experts (Adam
    /// then leaves them exactly as they are: its moments stay 0).
    /// With `expert_anchor` > 0, adds the gradient of
    /// `expert_anchor * ||theta_e - theta_e0||^2` over the experts' weights.
    fn expert_gradients(&self, grads: &mut [Tensor]) {
        let Some(gate) = gate_param_count(&self.actor) else { return };
        let actor_updates = self.updates.saturating_sub(self.config.critic_warmup_updates as u64);
        if self.config.freeze_experts || actor_updates < self.config.gate_first_updates {
            for g in grads.iter_mut().skip(gate) {
                g.data_mut().fill(0.0);
            }
            return;
        }
        let w = self.config.expert_anchor as f32;
        if w > 0.0 && self.expert_anchor.len() + gate == grads.len() {
            let params = self.actor.params();
            for ((g, p), a) in grads.iter_mut().skip(gate).zip(params.iter().skip(gate)).zip(&self.expert_anchor) {
                for ((gi, &pi), &ai) in g.data_mut().iter_mut().zip(p.data()).zip(a.data()) {
                    *gi += 2.0 * w * (pi - ai);
                }
            }
        }
    }

    /// One gradient update of every network on `batch` (section 3.2). The
    /// first `critic_warmup_updates` leave the actor and the temperature as
    /// they are.
    ///
    /// With [`Sac::threads`] above 1 the independent parts (the twin
    /// critics, and in the paper variant the policy and the critics) run
    /// on two threads, cut into separate tapes that repeat the one-thread
    /// tape's operations exactly: the result is bit-identical.
    pub fn update(&mut self, batch: &Batch, rng: &mut Rng) -> Result<UpdateStats, SacError> {
        let b = batch.obs.rows();
        let eps = normal(b, self.act_dim, rng);
        let eps_next = normal(b, self.act_dim, rng);
        self.update_with_noise(batch, &eps, &eps_next, None)
    }

    /// [`Sac::update`] with its reparameterisation noise given rather than
    /// drawn: `eps` (`B x dim(A)` standard-normal) samples the policy at
    /// `batch.obs` (the actor loss, V's target, the temperature), `eps_next`
    /// at `batch.next_obs` (the twin-Q variant's target; unused by the V
    /// net). `update` is this with both drawn from `rng`, in that order.
    ///
    /// With a `trace`, also records the gradients each optimiser steps
    /// with and the critics' target, to check the update against another
    /// implementation (`examples/sb3_crosscheck.rs`); the update then runs
    /// on one thread (the two-thread one gives the same bits).
    ///
    /// Every product of the update runs in `config.precision`.
    pub fn update_with_noise(
        &mut self,
        batch: &Batch,
        eps: &Tensor,
        eps_next: &Tensor,
        trace: Option<&mut UpdateTrace>,
    ) -> Result<UpdateStats, SacError> {
        mes_nn::with_precision(self.config.precision, || self.update_in_precision(batch, eps, eps_next, trace))
    }

    fn update_in_precision(
        &mut self,
        batch: &Batch,
        eps: &Tensor,
        eps_next: &Tensor,
        mut trace: Option<&mut UpdateTrace>,
    ) -> Result<UpdateStats, SacError> {
        let b = batch.obs.rows();
        for (name, e) in [("eps", eps), ("eps_next", eps_next)] {
            if e.shape() != (b, self.act_dim) {
                return Err(SacError::Env(format!(
                    "update noise `{name}` is {:?}; the batch needs {:?} (batch x actions)",
                    e.shape(),
                    (b, self.act_dim)
                )));
            }
        }
        let alpha = self.alpha() as f32;
        let mut stats = UpdateStats { alpha: f64::from(alpha), ..UpdateStats::default() };
        let update = self.updates;
        let parallel = self.threads > 1 && trace.is_none();
        // After a warm start the critics learn first: an untrained Q would
        // pull a cloned actor anywhere.
        let frozen = self.updates < self.config.critic_warmup_updates as u64;
        let args = PolicyArgs {
            eps,
            alpha,
            smoothness: self.config.smoothness as f32,
            log_std_bounds: self.log_std_bounds(),
            bc_weight: self.config.bc_weight as f32,
            update,
        };

        if self.config.variant == Variant::ValueNet {
            // The policy (and V's target) see the critics before this
            // update, as in SAC with a value network.
            let (v, v_target) = self.v.as_mut().expect("value-net variant");
            let v_opt = self.v_opt.as_mut().expect("value-net variant");
            let (actor, qs, gamma) = (&self.actor, (&self.q1, &self.q2), self.config.gamma as f32);
            let [pool_a, pool_b] = &mut self.side;
            let (policy, critic) = if parallel {
                let policy = || {
                    let out = policy_grads(pool_a, actor, qs, batch, args)?;
                    let v_loss = value_step(pool_a, (v, v_opt), &batch.obs, &out.soft_v, update, None)?;
                    Ok::<_, SacError>((out, v_loss))
                };
                let critic = || {
                    let y = bootstrap(batch, gamma, &value_of(pool_b, v_target, &batch.next_obs));
                    critic_grads(pool_b, qs, batch, &y)
                };
                mes_nn::join(policy, critic)
            } else {
                let y = bootstrap(batch, gamma, &value_of(&mut self.pool, v_target, &batch.next_obs));
                if let Some(t) = trace.as_deref_mut() {
                    t.q_target = y.clone();
                }
                let out = policy_grads(&mut self.pool, actor, qs, batch, args);
                (out.map(|out| (out, 0.0)), critic_grads(&mut self.pool, qs, batch, &y))
            };
            let (mut out, v_loss) = policy?;
            stats.pi_loss = out.record(&mut stats);
            if !frozen {
                self.expert_gradients(&mut out.grads);
                if let Some(t) = trace.as_deref_mut() {
                    t.actor_grads.clone_from(&out.grads);
                }
                self.actor_opt.step(self.actor.params_mut(), &out.grads)?;
            }
            let grads = std::mem::take(&mut out.grads);
            let q_home = if parallel {
                give_back(&mut self.side[0], grads);
                Home::SideB
            } else {
                give_back(&mut self.pool, grads);
                Home::Main
            };
            stats.q_loss = self.critic_apply(critic, q_home, trace.as_deref_mut())?;
            stats.v_loss = if parallel {
                v_loss
            } else {
                let (v, _) = self.v.as_mut().expect("value-net variant");
                let v_opt = self.v_opt.as_mut().expect("value-net variant");
                let record = trace.as_deref_mut().map(|t| &mut t.value_grads);
                value_step(&mut self.pool, (v, v_opt), &batch.obs, &out.soft_v, update, record)?
            };
        } else if self.config.variant == Variant::CrossQ {
            let next_args = PolicyArgs { eps: eps_next, ..args };
            stats.q_loss = self.crossq_critic_step(batch, next_args, trace.as_deref_mut())?;
            // The stepped critics in evaluation mode (the policy loss's forward).
            self.actor_step(batch, args, frozen, &mut stats, trace.as_deref_mut())?;
        } else if parallel {
            self.twin_q_on_two_lanes(batch, (args, eps_next), frozen, &mut stats)?;
        } else {
            // The twin-Q variant updates the critics first, as stable-baselines3 does.
            let targets = self.q_targets.as_ref().expect("twin-Q variant");
            let next_args = PolicyArgs { eps: eps_next, ..args };
            let next_value = soft_q_of(&mut self.pool, &self.actor, targets, &batch.next_obs, next_args);
            let y = bootstrap(batch, self.config.gamma as f32, &next_value);
            if let Some(t) = trace.as_deref_mut() {
                t.q_target = y.clone();
            }
            let critic = critic_grads(&mut self.pool, (&self.q1, &self.q2), batch, &y);
            stats.q_loss = self.critic_apply(critic, Home::Main, trace.as_deref_mut())?;
            self.actor_step(batch, args, frozen, &mut stats, trace.as_deref_mut())?;
        }

        // Temperature (eq. 4): d/d log(alpha) of -log(alpha) (log pi + H) is -(log pi + H).
        if !frozen {
            let grad = -(-stats.entropy + self.target_entropy());
            if let Some(t) = trace {
                t.log_alpha_grad = Some(grad as f32);
            }
            self.alpha_opt.step(vec![&mut self.log_alpha], &[Tensor::scalar(grad as f32)])?;
        }

        let tau = self.config.tau as f32;
        if let Some((v, v_target)) = &mut self.v {
            polyak_update(v_target, v, tau);
        }
        if let Some((t1, t2)) = &mut self.q_targets {
            polyak_update(t1, &self.q1, tau);
            polyak_update(t2, &self.q2, tau);
        }
        self.updates += 1;
        Ok(stats)
    }

    /// The policy loss on the current critics and, unless frozen, the
    /// actor's step (one tape, the main pool).
    fn actor_step(
        &mut self,
        batch: &Batch,
        args: PolicyArgs<'_>,
        frozen: bool,
        stats: &mut UpdateStats,
        trace: Option<&mut UpdateTrace>,
    ) -> Result<(), SacError> {
        let mut out = policy_grads(&mut self.pool, &self.actor, (&self.q1, &self.q2), batch, args)?;
        stats.pi_loss = out.record(stats);
        if !frozen {
            self.expert_gradients(&mut out.grads);
            if let Some(t) = trace {
                t.actor_grads.clone_from(&out.grads);
            }
            self.actor_opt.step(self.actor.params_mut(), &out.grads)?;
        }
        give_back(&mut self.pool, out.grads);
        Ok(())
    }

    /// Steps both critics with their gradients, then returns the gradient
    /// buffers to the pools they came from; returns the loss.
    fn critic_apply(
        &mut self,
        critic: Result<(f64, Vec<Tensor>), SacError>,
        home: Home,
        trace: Option<&mut UpdateTrace>,
    ) -> Result<f64, SacError> {
        let (loss, grads) = step_critics((&mut self.q1, &mut self.q2), &mut self.q_opt, critic, self.updates, trace)?;
        match home {
            Home::Main => give_back(&mut self.pool, grads),
            Home::SideB => give_back(&mut self.side[1], grads),
        }
        Ok(loss)
    }
}

/// Steps both critics with their gradients (checked finite); returns the
/// loss and the gradients, for the caller to give back to their pools.
fn step_critics(
    (q1, q2): (&mut Mlp, &mut Mlp),
    opt: &mut Adam,
    critic: Result<(f64, Vec<Tensor>), SacError>,
    update: u64,
    trace: Option<&mut UpdateTrace>,
) -> Result<(f64, Vec<Tensor>), SacError> {
    let (loss, grads) = critic?;
    finite("q_loss", loss, update)?;
    if let Some(t) = trace {
        t.critic_grads.clone_from(&grads);
    }
    let params: Vec<&mut Tensor> = q1.params_mut().into_iter().chain(q2.params_mut()).collect();
    opt.step(params, &grads)?;
    Ok((loss, grads))
}

/// The pool a batch of gradients was taken from.
#[derive(Clone, Copy, Debug)]
enum Home {
    Main,
    /// The second side tape (the V variant's critic branch).
    SideB,
}

/// Returns gradient buffers to a pool once an optimiser has used them: the
/// next update's backward takes them again instead of fresh pages (which
/// cost 137 page faults an update on one thread before).
fn give_back(pool: &mut TensorPool, grads: Vec<Tensor>) {
    for g in grads {
        pool.recycle(g);
    }
}

#[cfg(test)]
mod crossq_tests;
#[cfg(test)]
mod tests;
