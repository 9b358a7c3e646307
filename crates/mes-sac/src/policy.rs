//! The actor: a tanh-squashed Gaussian policy `a = tanh(N(mu(s), sigma(s)))`
//! (section 3.2) whose network is an MLP, a MELA or a MoE net.
//!
//! The network outputs `2 dim(A)` columns: the mean `mu` and the log
//! standard deviation, clamped as in stable-baselines3. One output layer of
//! `2 dim(A)` is the same function as SB3's two heads.

use std::path::Path;

use mes_nn::{
    Activation, Graph, MelaNet, MelaWorkspace, Mlp, MlpConfig, MlpWorkspace, Module, MoeNet, MoeWorkspace,
    MultiExpertConfig, Network, Precision, Rng, Scalar, Tensor, Var,
};

use crate::config::ActorKind;
use crate::{SacConfig, SacError};

/// The actor network, one of the three kinds SAC can train.
#[derive(Clone, Debug, PartialEq)]
pub enum PolicyNet {
    Mlp(Mlp),
    Mela(MelaNet),
    Moe(MoeNet),
}

impl PolicyNet {
    /// A seeded network of `config.actor`'s kind reading the whole observation.
    pub fn new(config: &SacConfig, obs_dim: usize, act_dim: usize, rng: &mut Rng) -> Result<Self, SacError> {
        let sizes = |input: usize, output: usize| {
            let mut s = vec![input];
            s.extend(&config.hidden);
            s.push(output);
            MlpConfig { sizes: s, hidden: Activation::Relu, output: Activation::Identity, norm: Default::default() }
        };
        let multi = |experts: usize| MultiExpertConfig {
            obs_dim,
            gate: sizes(obs_dim, experts),
            gate_inputs: (0..obs_dim).collect(),
            expert: sizes(obs_dim, 2 * act_dim),
            expert_inputs: vec![(0..obs_dim).collect(); experts],
        };
        Ok(match config.actor {
            ActorKind::Mlp => PolicyNet::Mlp(Mlp::new(sizes(obs_dim, 2 * act_dim), rng)?),
            ActorKind::Mela { experts } => PolicyNet::Mela(MelaNet::new(&multi(experts), rng)?),
            ActorKind::Moe { experts, blend } => PolicyNet::Moe(MoeNet::new(&multi(experts), rng)?.with_blend(blend)?),
        })
    }

    fn net(&self) -> &dyn Network<f32> {
        match self {
            PolicyNet::Mlp(n) => n,
            PolicyNet::Mela(n) => n,
            PolicyNet::Moe(n) => n,
        }
    }

    pub fn kind(&self) -> &'static str {
        match self {
            PolicyNet::Mlp(_) => "mlp",
            PolicyNet::Mela(_) => "mela",
            PolicyNet::Moe(_) => "moe",
        }
    }

    pub fn save(&self, path: &Path) -> Result<(), SacError> {
        match self {
            PolicyNet::Mlp(n) => mes_nn::save(n, path)?,
            PolicyNet::Mela(n) => mes_nn::save(n, path)?,
            PolicyNet::Moe(n) => mes_nn::save(n, path)?,
        }
        Ok(())
    }

    /// Loads a network of the given kind (`mlp`, `mela`, `moe`).
    pub fn load(kind: &str, path: &Path) -> Result<Self, SacError> {
        Ok(match kind {
            "mlp" => PolicyNet::Mlp(mes_nn::load(path)?),
            "mela" => PolicyNet::Mela(mes_nn::load(path)?),
            "moe" => PolicyNet::Moe(mes_nn::load(path)?),
            other => {
                return Err(SacError::Checkpoint {
                    path: path.into(),
                    message: format!("unknown actor kind `{other}`"),
                });
            }
        })
    }
}

impl Module<f32> for PolicyNet {
    fn params(&self) -> Vec<&Tensor> {
        match self {
            PolicyNet::Mlp(n) => n.params(),
            PolicyNet::Mela(n) => n.params(),
            PolicyNet::Moe(n) => n.params(),
        }
    }

    fn params_mut(&mut self) -> Vec<&mut Tensor> {
        match self {
            PolicyNet::Mlp(n) => n.params_mut(),
            PolicyNet::Mela(n) => n.params_mut(),
            PolicyNet::Moe(n) => n.params_mut(),
        }
    }

    fn param_names(&self) -> Vec<String> {
        match self {
            PolicyNet::Mlp(n) => n.param_names(),
            PolicyNet::Mela(n) => n.param_names(),
            PolicyNet::Moe(n) => n.param_names(),
        }
    }
}

impl Network<f32> for PolicyNet {
    fn input_dim(&self) -> usize {
        self.net().input_dim()
    }

    fn output_dim(&self) -> usize {
        self.net().output_dim()
    }

    fn forward(&self, g: &mut Graph<'_, f32>, params: &[Var], x: Var) -> Var {
        self.net().forward(g, params, x)
    }
}

/// The outputs of one reparametrised sample on the tape.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// `tanh(mu + sigma * eps)`, in `[-1, 1]`, `B x dim(A)`.
    pub action: Var,
    /// `log pi(a | s)` with the tanh correction, `B x 1`.
    pub log_prob: Var,
    /// The deterministic action `tanh(mu)`, `B x dim(A)`.
    pub mean_action: Var,
}

/// Samples `a = tanh(mu + sigma eps)` for given standard-normal `eps` (`B x dim(A)`).
///
/// `log pi(a|s) = sum_j [-eps_j^2 / 2 - log sigma_j - ln(2 pi) / 2] - sum_j log(1 - tanh(u_j)^2)`,
/// the last term computed stably as `2 (ln 2 - u - softplus(-2u))`; on a
/// bf16 tape by the fused [`Graph::squash`] (other bits, same values to f32
/// accuracy).
/// Generic over the element type so the losses can be checked in f64.
pub fn sample<T: Scalar, N: Network<T> + ?Sized>(
    g: &mut Graph<'_, T>,
    net: &N,
    params: &[Var],
    obs: Var,
    eps: &Tensor<T>,
    log_std_bounds: (T, T),
) -> Sample {
    let d = eps.cols();
    let half = T::from_f64(0.5);
    let half_ln_2pi = T::from_f64(0.5 * (2.0 * std::f64::consts::PI).ln());
    let out = net.forward(g, params, obs);
    let mu = g.slice_cols(out, 0, d);
    let raw_log_std = g.slice_cols(out, d, 2 * d);
    let log_std = g.clamp(raw_log_std, log_std_bounds.0, log_std_bounds.1);
    let std = g.exp(log_std);
    // The constant part of the Gaussian log-density: it depends on eps only.
    let gauss_const = Tensor::from_fn(eps.rows(), 1, |r, _| {
        let sq = eps.row(r).iter().fold(T::ZERO, |acc, &e| acc + e * e);
        T::ZERO - half * sq - T::from_f64(d as f64) * half_ln_2pi
    });
    let eps = g.input(eps.clone());
    let noise = g.mul(std, eps);
    let u = g.add(mu, noise);
    // The bf16 update takes the fused squash (one vectorised pass, see
    // mes-nn's `Graph::squash`); f32 keeps the composed ops, in the same
    // order as ever, and so its bits.
    let fused = g.precision() == Precision::Bf16;
    let (action, log_det) = if fused {
        let (a, ld) = g.squash(u);
        (a, Some(ld))
    } else {
        (g.tanh(u), None)
    };
    let sum_log_std = g.sum_rows(log_std);
    let c = g.input(gauss_const);
    let log_prob_u = g.sub(c, sum_log_std);
    let correction = log_det.unwrap_or_else(|| {
        let minus_2u = g.scale(u, T::from_f64(-2.0));
        let sp = g.softplus(minus_2u);
        let u_plus_sp = g.add(u, sp);
        let per_dim = g.scale(u_plus_sp, T::from_f64(-2.0));
        let per_dim = g.add_scalar(per_dim, T::from_f64(2.0 * std::f64::consts::LN_2));
        g.sum_rows(per_dim)
    });
    let log_prob = g.sub(log_prob_u, correction);
    let mean_action = if fused { g.squash_tanh(mu) } else { g.tanh(mu) };
    Sample { action, log_prob, mean_action }
}

/// Batch-1 buffers for acting without a tape.
#[derive(Clone, Debug)]
pub enum PolicyWorkspace {
    Mlp(MlpWorkspace),
    Mela(MelaWorkspace),
    Moe(MoeWorkspace),
}

impl PolicyWorkspace {
    pub fn new(net: &PolicyNet) -> Self {
        match net {
            PolicyNet::Mlp(n) => PolicyWorkspace::Mlp(MlpWorkspace::new(n.config())),
            PolicyNet::Mela(n) => PolicyWorkspace::Mela(MelaWorkspace::new(n)),
            PolicyNet::Moe(n) => PolicyWorkspace::Moe(MoeWorkspace::new(n)),
        }
    }
}

/// Writes the network's raw `[mu, log_std]` for one observation into `out`.
pub fn forward_one(net: &PolicyNet, obs: &[f32], ws: &mut PolicyWorkspace, out: &mut [f32]) {
    match (net, ws) {
        (PolicyNet::Mlp(n), PolicyWorkspace::Mlp(w)) => n.forward_into(obs, w, out),
        (PolicyNet::Mela(n), PolicyWorkspace::Mela(w)) => n.forward_into(obs, w, out),
        (PolicyNet::Moe(n), PolicyWorkspace::Moe(w)) => n.forward_into(obs, w, out),
        _ => panic!("PolicyWorkspace made for another network kind"),
    }
}
