//! The SAC agent: networks, optimisers, temperature, and one gradient update.

use mes_nn::{
    Activation, Adam, AdamConfig, Graph, Mlp, MlpConfig, Module, Network, Rng, Tensor, TensorPool, Var, polyak_update,
};
use rand_distr::{Distribution, StandardNormal};

use crate::losses::{PolicyInputs, critic_loss, policy_loss, twin_q, value_loss};
use crate::policy::{PolicyNet, PolicyWorkspace, forward_one, sample};
use crate::replay::Batch;
use crate::{SacConfig, SacError, Variant};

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

/// Networks of SAC. Invariant: `v`/`v_target` exist iff the variant is
/// `ValueNet`; `q1_target`/`q2_target` iff it is `TwinQ`.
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
    pool: TensorPool,
    ws: PolicyWorkspace,
    raw: Vec<f32>,
}

fn mlp_config(config: &SacConfig, input: usize, output: usize) -> MlpConfig {
    let mut sizes = vec![input];
    sizes.extend(&config.hidden);
    sizes.push(output);
    MlpConfig { sizes, hidden: Activation::Relu, output: Activation::Identity }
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
        let actor = PolicyNet::new(&config, obs_dim, act_dim, rng)?;
        let q1 = Mlp::new(mlp_config(&config, obs_dim + act_dim, 1), rng)?;
        let q2 = Mlp::new(mlp_config(&config, obs_dim + act_dim, 1), rng)?;
        let v = match config.variant {
            Variant::ValueNet => {
                let v = Mlp::new(mlp_config(&config, obs_dim, 1), rng)?;
                Some((v.clone(), v))
            }
            Variant::TwinQ => None,
        };
        let q_targets = (config.variant == Variant::TwinQ).then(|| (q1.clone(), q2.clone()));
        let adam = AdamConfig { lr: config.lr, max_grad_norm: config.max_grad_norm, ..AdamConfig::default() };
        let actor_opt = Adam::new(adam.clone(), &actor.params())?;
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
            pool: TensorPool::new(),
            ws,
            raw,
        })
    }

    pub fn config(&self) -> &SacConfig {
        &self.config
    }

    pub fn actor(&self) -> &PolicyNet {
        &self.actor
    }

    pub fn alpha(&self) -> f64 {
        f64::from(self.log_alpha.item()).exp()
    }

    pub fn updates(&self) -> u64 {
        self.updates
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

    /// One gradient update of every network on `batch` (section 3.2).
    pub fn update(&mut self, batch: &Batch, rng: &mut Rng) -> Result<UpdateStats, SacError> {
        let b = batch.obs.rows();
        let alpha = self.alpha() as f32;
        let eps = normal(b, self.act_dim, rng);
        let eps_next = normal(b, self.act_dim, rng);
        let mut stats = UpdateStats { alpha: f64::from(alpha), ..UpdateStats::default() };
        let update = self.updates;

        // Bootstrap targets y = r + gamma (1 - done) V'(s'), without gradients.
        let bounds = self.log_std_bounds();
        let next_value = match (&self.v, &self.q_targets) {
            (Some((_, v_target)), _) => value_of(&mut self.pool, v_target, &batch.next_obs),
            (None, Some(targets)) => {
                soft_q_of(&mut self.pool, &self.actor, targets, &batch.next_obs, &eps_next, alpha, bounds)
            }
            (None, None) => unreachable!("a variant has a V or target Q networks"),
        };
        let gamma = self.config.gamma as f32;
        let y = Tensor::from_fn(b, 1, |r, _| {
            batch.reward.get(r, 0) + gamma * (1.0 - batch.done.get(r, 0)) * next_value.get(r, 0)
        });

        // Paper variant: the policy (and V's target) see the critics before
        // this update, as in SAC with a value network; the twin-Q variant
        // updates the critics first, as stable-baselines3 does.
        let mut v_target = None;
        if self.config.variant == Variant::ValueNet {
            let (pi, soft_v) = self.policy_step(batch, &eps, alpha, &mut stats, update)?;
            v_target = Some(soft_v);
            stats.pi_loss = pi;
        }
        stats.q_loss = finite("q_loss", self.critic_step(batch, &y)?, update)?;
        if let Some(target) = v_target {
            stats.v_loss = finite("v_loss", self.value_step(&batch.obs, &target)?, update)?;
        }
        if self.config.variant == Variant::TwinQ {
            stats.pi_loss = self.policy_step(batch, &eps, alpha, &mut stats, update)?.0;
        }

        // Temperature (eq. 4): d/d log(alpha) of -log(alpha) (log pi + H) is -(log pi + H).
        let grad = -(-stats.entropy + self.target_entropy());
        self.alpha_opt.step(vec![&mut self.log_alpha], &[Tensor::scalar(grad as f32)])?;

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

    /// Twin-Q regression towards `y` (eq. 8); returns the loss.
    fn critic_step(&mut self, batch: &Batch, y: &Tensor) -> Result<f64, SacError> {
        let (loss, grads) = {
            let mut g = Graph::with_pool(std::mem::take(&mut self.pool));
            let (p1, p2) = (g.params(self.q1.params()), g.params(self.q2.params()));
            let (s, a, yv) = (g.constant(&batch.obs), g.constant(&batch.act), g.constant(y));
            let loss = critic_loss(&mut g, (&self.q1, &self.q2), (&p1, &p2), s, a, yv);
            g.backward(loss)?;
            let all: Vec<Var> = p1.iter().chain(&p2).copied().collect();
            let out = (f64::from(g.value(loss).item()), g.take_grads(&all));
            self.pool = g.into_pool();
            out
        };
        finite("q_loss", loss, self.updates)?;
        let params: Vec<&mut Tensor> = self.q1.params_mut().into_iter().chain(self.q2.params_mut()).collect();
        self.q_opt.step(params, &grads)?;
        Ok(loss)
    }

    /// V regression towards `min Q(s, a~pi) - alpha log pi` (eq. 9).
    fn value_step(&mut self, obs: &Tensor, target: &Tensor) -> Result<f64, SacError> {
        let (v, _) = self.v.as_mut().expect("value-net variant");
        let opt = self.v_opt.as_mut().expect("value-net variant");
        let mut g = Graph::with_pool(std::mem::take(&mut self.pool));
        let p = g.params(v.params());
        let (x, t) = (g.constant(obs), g.constant(target));
        let loss_var = value_loss(&mut g, v, &p, x, t);
        g.backward(loss_var)?;
        let loss = f64::from(g.value(loss_var).item());
        let grads = g.take_grads(&p);
        self.pool = g.into_pool();
        finite("v_loss", loss, self.updates)?;
        opt.step(v.params_mut(), &grads)?;
        Ok(loss)
    }

    /// The policy loss of eq. 6 with the smoothness term of eq. 5; returns
    /// the loss and the soft value `min Q - alpha log pi` of the samples.
    fn policy_step(
        &mut self,
        batch: &Batch,
        eps: &Tensor,
        alpha: f32,
        stats: &mut UpdateStats,
        update: u64,
    ) -> Result<(f64, Tensor), SacError> {
        let bounds = self.log_std_bounds();
        let mut g = Graph::with_pool(std::mem::take(&mut self.pool));
        let pa = g.params(self.actor.params());
        let x = g.constant(&batch.obs);
        let (p1, p2) = (g.constants(self.q1.params()), g.constants(self.q2.params()));
        let joint_pos = (batch.joint_pos.cols() == self.act_dim).then(|| g.constant(&batch.joint_pos));
        let inputs =
            PolicyInputs { eps, alpha, smoothness: self.config.smoothness as f32, joint_pos, log_std_bounds: bounds };
        let pl = policy_loss(&mut g, (&self.actor, &pa), (&self.q1, &self.q2), (&p1, &p2), x, inputs);
        g.backward(pl.loss)?;
        let pi_loss = finite("pi_loss", f64::from(g.value(pl.loss).item()), update)?;
        if let Some(sm) = pl.smooth {
            stats.smooth_loss = f64::from(g.value(sm).item());
        }
        let logp = g.value(pl.log_prob);
        stats.entropy = -logp.data().iter().map(|&v| f64::from(v)).sum::<f64>() / logp.len() as f64;
        let soft_v = g.value(pl.per_sample).map(|v| -v);
        let grads = g.take_grads(&pa);
        self.pool = g.into_pool();
        self.actor_opt.step(self.actor.params_mut(), &grads)?;
        Ok((pi_loss, soft_v))
    }
}

/// `V(obs)` of a frozen value network.
fn value_of(pool: &mut TensorPool, v: &Mlp, obs: &Tensor) -> Tensor {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let p = g.constants(v.params());
    let x = g.constant(obs);
    let out = v.forward(&mut g, &p, x);
    let value = g.value(out).clone();
    *pool = g.into_pool();
    value
}

/// `min_j Q'_j(s', a') - alpha log pi(a'|s')` with `a' ~ pi(s')` (twin-Q target).
fn soft_q_of(
    pool: &mut TensorPool,
    actor: &PolicyNet,
    (t1, t2): &(Mlp, Mlp),
    obs: &Tensor,
    eps: &Tensor,
    alpha: f32,
    bounds: (f32, f32),
) -> Tensor {
    let mut g = Graph::with_pool(std::mem::take(pool));
    let pa = g.constants(actor.params());
    let x = g.constant(obs);
    let s = sample(&mut g, actor, &pa, x, eps, bounds);
    let sa = g.concat(&[x, s.action]);
    let (p1, p2) = (g.constants(t1.params()), g.constants(t2.params()));
    let (q1, q2) = twin_q(&mut g, (t1, t2), (&p1, &p2), sa);
    let q = g.minimum(q1, q2);
    let ent = g.scale(s.log_prob, alpha);
    let soft = g.sub(q, ent);
    let value = g.value(soft).clone();
    *pool = g.into_pool();
    value
}
