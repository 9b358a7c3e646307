//! Behaviour cloning of the actor: a warm start from demonstrations, beyond
//! the paper (which trains every expert from scratch with SAC). Fitting the
//! deterministic action `tanh(mu(s))` to a controller's actions puts the
//! actor where SAC can improve it instead of searching 12-dimensional
//! action space from nothing; the log standard deviation is pulled to a
//! chosen value so exploration starts narrow around the clone.

use mes_nn::{Adam, AdamConfig, Graph, Module, Network, Rng, Scalar, Tensor, Var};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::error::config_error;
use crate::{Sac, SacError};

/// Settings of [`Sac::behaviour_clone`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct CloneConfig {
    /// Passes over the demonstrations. Typical 20-50.
    pub epochs: usize,
    pub batch_size: usize,
    /// Adam learning rate (a fresh optimiser; SAC's keeps its own state).
    pub lr: f64,
    /// The log standard deviation the clone starts with: -1.6 is a std of
    /// about 0.2 in pre-squash action units.
    pub log_std: f64,
    /// Weight of the log-std term against the action error.
    pub log_std_weight: f64,
}

impl Default for CloneConfig {
    fn default() -> Self {
        Self { epochs: 30, batch_size: 256, lr: 1e-3, log_std: -1.6, log_std_weight: 0.01 }
    }
}

impl CloneConfig {
    pub fn validate(&self) -> Result<(), SacError> {
        if self.epochs == 0 || self.epochs > 10_000 {
            return Err(config_error("clone.epochs", self.epochs, "must be in [1, 10000]"));
        }
        if self.batch_size == 0 {
            return Err(config_error("clone.batch_size", 0, "must be positive"));
        }
        if !(self.lr > 0.0 && self.lr < 1.0) {
            return Err(config_error("clone.lr", self.lr, "must be in (0, 1)"));
        }
        if !(self.log_std.is_finite() && (-10.0..=2.0).contains(&self.log_std)) {
            return Err(config_error("clone.log_std", self.log_std, "must be in [-10, 2]"));
        }
        if !(self.log_std_weight.is_finite() && self.log_std_weight >= 0.0) {
            return Err(config_error("clone.log_std_weight", self.log_std_weight, "must be finite and >= 0"));
        }
        Ok(())
    }
}

/// The parts of [`clone_loss`] on the tape.
#[derive(Clone, Copy, Debug)]
pub struct CloneLoss {
    /// `mean (tanh(mu) - a*)^2`.
    pub action: Var,
    /// What is minimised: `action + w mean (log_std - c)^2`.
    pub total: Var,
}

/// The cloning loss on a batch: `mean_{b,j} (tanh(mu_j(s_b)) - a*_bj)^2 +
/// w mean_{b,j} (log_std_j(s_b) - c)^2`, with `net`'s output laid out as
/// the actor's `[mu, log_std]`.
pub fn clone_loss<T: Scalar, N: Network<T> + ?Sized>(
    g: &mut Graph<'_, T>,
    net: &N,
    params: &[Var],
    obs: Var,
    target: Var,
    log_std: T,
    log_std_weight: T,
) -> CloneLoss {
    let out = net.forward(g, params, obs);
    let d = net.output_dim() / 2;
    let mu = g.slice_cols(out, 0, d);
    let raw_log_std = g.slice_cols(out, d, 2 * d);
    let action = g.tanh(mu);
    let err = g.sub(action, target);
    let sq = g.square(err);
    let action_loss = g.mean(sq);
    let shifted = g.add_scalar(raw_log_std, T::ZERO - log_std);
    let sq = g.square(shifted);
    let std_loss = g.mean(sq);
    let std_loss = g.scale(std_loss, log_std_weight);
    CloneLoss { action: action_loss, total: g.add(action_loss, std_loss) }
}

impl Sac {
    /// Fits the actor to demonstrations: `obs` (`n x obs_dim`, row-major) and
    /// the actions in `[-1, 1]` a controller chose there (`n x act_dim`).
    /// Returns the mean action error `mean (tanh(mu) - a*)^2` of each epoch.
    /// Deterministic for a given `rng`.
    pub fn behaviour_clone(
        &mut self,
        obs: &[f32],
        actions: &[f32],
        config: &CloneConfig,
        rng: &mut Rng,
    ) -> Result<Vec<f64>, SacError> {
        config.validate()?;
        let (od, ad) = (self.obs_dim, self.act_dim);
        let n = obs.len() / od;
        if n == 0 || obs.len() != n * od || actions.len() != n * ad {
            return Err(SacError::Env(format!(
                "behaviour cloning needs n x {od} observations and n x {ad} actions, got {} and {} values",
                obs.len(),
                actions.len()
            )));
        }
        if let Some(a) = actions.iter().find(|a| !(a.abs() <= 1.0)) {
            return Err(SacError::Env(format!("a demonstrated action {a} lies outside [-1, 1]")));
        }
        let adam = AdamConfig { lr: config.lr, ..AdamConfig::default() };
        let mut opt = Adam::new(adam, &self.actor.params())?;
        let mut order: Vec<usize> = (0..n).collect();
        let mut losses = Vec::with_capacity(config.epochs);
        let b = config.batch_size.min(n);
        for _ in 0..config.epochs {
            order.shuffle(rng);
            let (mut sum, mut batches) = (0.0, 0);
            for chunk in order.chunks(b).filter(|c| c.len() == b) {
                let x = Tensor::from_fn(b, od, |r, c| obs[chunk[r] * od + c]);
                let y = Tensor::from_fn(b, ad, |r, c| actions[chunk[r] * ad + c]);
                let mut g = Graph::new();
                let p = g.params(self.actor.params());
                let (xv, yv) = (g.input(x), g.input(y));
                let (c, w) = (config.log_std as f32, config.log_std_weight as f32);
                let loss = clone_loss(&mut g, &self.actor, &p, xv, yv, c, w);
                g.backward(loss.total)?;
                sum += f64::from(g.value(loss.action).item());
                batches += 1;
                let grads = g.take_grads(&p);
                drop(g);
                opt.step(self.actor.params_mut(), &grads)?;
            }
            let mean = sum / batches.max(1) as f64;
            if !mean.is_finite() {
                return Err(SacError::NonFinite {
                    what: "behaviour-cloning loss".into(),
                    epoch: losses.len() + 1,
                    update: 0,
                    value: mean.to_string(),
                });
            }
            losses.push(mean);
        }
        Ok(losses)
    }
}
