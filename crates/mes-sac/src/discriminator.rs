//! Expert diversification (section 4.3): a discriminator `q_phi(z | s^D)`
//! learns which expert is acting from the discriminator state `s^D`, and
//! the policy earns `w (log q_phi(z | s^D) - log(1/N))` (eq. 19, shifted so
//! a discriminator at chance pays 0), so experts are pushed towards states
//! that tell them apart.
//!
//! The paper writes a one-hot skill `z`, as in DIAYN where the skill is
//! drawn per episode. MES blends every expert at every step, so there is no
//! drawn skill: `z` here is the expert the gate weighs most in the state the
//! action was taken in (`argmax_i alpha_i(s)`), the expert most responsible
//! for the next state `s'`, whose `s^D` the discriminator reads.

use std::path::Path;

use mes_nn::{
    Activation, Adam, AdamConfig, AdamState, GateWorkspace, Graph, Mlp, MlpConfig, MlpWorkspace, Module, Network, Rng,
    Tensor, seeded_rng,
};
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::error::config_error;
use crate::{PolicyNet, RewardHook, SacError};

/// The file of a checkpoint that holds the discriminator.
pub(crate) const FILE: &str = "discriminator.safetensors";

/// Settings of the diversity term (`[stage2.diversity]` of a pipeline).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct DiscriminatorConfig {
    /// Weight `w` of the reward term; the step rewards are at most 1, so
    /// typical 0.01-0.1.
    pub weight: f64,
    /// Hidden sizes of `q_phi` (paper: 300, 300).
    pub hidden: Vec<usize>,
    pub lr: f64,
    pub batch_size: usize,
    /// Labelled states kept (a ring buffer).
    pub capacity: usize,
    /// One discriminator update every this many env steps.
    pub update_every: usize,
}

impl Default for DiscriminatorConfig {
    fn default() -> Self {
        Self { weight: 0.05, hidden: vec![300, 300], lr: 3e-4, batch_size: 256, capacity: 100_000, update_every: 1 }
    }
}

impl DiscriminatorConfig {
    pub fn validate(&self) -> Result<(), SacError> {
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            return Err(config_error("diversity.weight", self.weight, "must be finite and >= 0"));
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h == 0 || h > 8192) {
            return Err(config_error("diversity.hidden", format!("{:?}", self.hidden), "sizes in [1, 8192]"));
        }
        if !(self.lr > 0.0 && self.lr < 1.0) {
            return Err(config_error("diversity.lr", self.lr, "must be in (0, 1)"));
        }
        if self.batch_size == 0 || self.capacity < self.batch_size || self.capacity > 10_000_000 {
            return Err(config_error(
                "diversity.capacity",
                self.capacity,
                "must hold at least one batch (batch_size > 0) and at most 10 000 000 states",
            ));
        }
        if self.update_every == 0 {
            return Err(config_error("diversity.update_every", 0, "must be positive"));
        }
        Ok(())
    }
}

/// Eq. 20: the mean cross entropy of `q_phi`'s logits on `s^D` against the
/// one-hot skills `z` (`B x N`).
pub fn discriminator_loss<T: mes_nn::Scalar>(
    g: &mut Graph<'_, T>,
    net: &Mlp<T>,
    params: &[Var],
    s_d: Var,
    z: Var,
) -> Var {
    let logits = net.forward(g, params, s_d);
    g.cross_entropy(logits, z)
}

use mes_nn::Var;

/// `q_phi(z | s^D)`, its optimiser and the states it learns from.
#[derive(Debug)]
pub struct Discriminator {
    config: DiscriminatorConfig,
    net: Mlp,
    opt: Adam,
    ws: MlpWorkspace,
    logits: Vec<f32>,
    /// Ring buffer of `s^D` rows and their skills.
    states: Vec<f32>,
    skills: Vec<usize>,
    next: usize,
    rng: Rng,
    dim: usize,
}

impl Discriminator {
    /// A fresh `q_phi` over `experts` skills reading `dim` values.
    pub fn new(config: DiscriminatorConfig, dim: usize, experts: usize, seed: u64) -> Result<Self, SacError> {
        config.validate()?;
        if dim == 0 || experts < 2 {
            return Err(SacError::Env(format!(
                "a diversity discriminator needs s^D values and at least 2 experts, got {dim} values and {experts} experts"
            )));
        }
        let mut rng = seeded_rng(seed);
        let mut sizes = vec![dim];
        sizes.extend(&config.hidden);
        sizes.push(experts);
        let net = Mlp::new(
            MlpConfig { sizes, hidden: Activation::Relu, output: Activation::Identity, norm: Default::default() },
            &mut rng,
        )?;
        let opt = Adam::new(AdamConfig { lr: config.lr, ..AdamConfig::default() }, &net.params())?;
        let ws = MlpWorkspace::new(net.config());
        Ok(Self {
            net,
            opt,
            ws,
            logits: vec![0.0; experts],
            states: Vec::new(),
            skills: Vec::new(),
            next: 0,
            rng,
            dim,
            config,
        })
    }

    pub fn experts(&self) -> usize {
        self.logits.len()
    }

    /// `log q_phi(z | s_d)`.
    pub fn log_prob(&mut self, s_d: &[f32], z: usize) -> f64 {
        self.net.forward_into(s_d, &mut self.ws, &mut self.logits);
        let max = self.logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let sum: f64 = self.logits.iter().map(|&l| f64::from(l - max).exp()).sum();
        f64::from(self.logits[z] - max) - sum.ln()
    }

    /// Stores a labelled state (the oldest goes once the buffer is full).
    pub fn push(&mut self, s_d: &[f32], z: usize) {
        let cap = self.config.capacity;
        if self.skills.len() < cap {
            self.states.extend_from_slice(s_d);
            self.skills.push(z);
        } else {
            self.states[self.next * self.dim..(self.next + 1) * self.dim].copy_from_slice(s_d);
            self.skills[self.next] = z;
        }
        self.next = (self.next + 1) % cap;
    }

    pub fn len(&self) -> usize {
        self.skills.len()
    }

    pub fn is_empty(&self) -> bool {
        self.skills.is_empty()
    }

    /// One Adam step of eq. 20 on a random batch, once a batch is stored;
    /// returns the loss and the batch accuracy (before the step).
    pub fn train_step(&mut self) -> Result<Option<(f64, f64)>, SacError> {
        let (n, b, k, d) = (self.skills.len(), self.config.batch_size, self.experts(), self.dim);
        if n < b {
            return Ok(None);
        }
        let rows: Vec<usize> = (0..b).map(|_| self.rng.random_range(0..n)).collect();
        let x = Tensor::from_fn(b, d, |r, c| self.states[rows[r] * d + c]);
        let z = Tensor::from_fn(b, k, |r, c| if self.skills[rows[r]] == c { 1.0 } else { 0.0 });
        let mut g = Graph::new();
        let p = g.params(self.net.params());
        let (xv, zv) = (g.input(x), g.input(z));
        let logits = self.net.forward(&mut g, &p, xv);
        let loss = g.cross_entropy(logits, zv);
        g.backward(loss)?;
        let out = g.value(logits);
        let hits = rows
            .iter()
            .enumerate()
            .filter(|&(r, &i)| {
                let row = out.row(r);
                (0..k).max_by(|&a, &c| row[a].total_cmp(&row[c])) == Some(self.skills[i])
            })
            .count();
        let value = f64::from(g.value(loss).item());
        let grads = g.take_grads(&p);
        drop(g);
        self.opt.step(self.net.params_mut(), &grads)?;
        Ok(Some((value, hits as f64 / b as f64)))
    }

    /// Writes the weights and optimiser state (not the stored states) to
    /// `dir/discriminator.safetensors`.
    pub fn save(&self, dir: &Path) -> Result<(), SacError> {
        let mut tensors: Vec<(String, &Tensor)> = self.net.param_names().into_iter().zip(self.net.params()).collect();
        let s = self.opt.state();
        for (i, (m, v)) in s.m.iter().zip(&s.v).enumerate() {
            tensors.push((format!("adam.m.{i}"), m));
            tensors.push((format!("adam.v.{i}"), v));
        }
        let step = s.step.to_string();
        let bytes = mes_nn::tensors_to_bytes(&tensors, &[("adam_step", step.as_str())])?;
        mes_nn::write_atomic(&dir.join(FILE), &bytes)?;
        Ok(())
    }

    /// Reads what [`Discriminator::save`] wrote; shapes must match.
    pub fn restore(&mut self, dir: &Path) -> Result<(), SacError> {
        let path = dir.join(FILE);
        let bytes = std::fs::read(&path).map_err(|source| SacError::Io { path: path.clone(), source })?;
        let mut file = mes_nn::tensors_from_bytes(&bytes, &path)?;
        for (name, t) in self.net.param_names().into_iter().zip(self.net.params_mut()) {
            *t = file.take(&name, t.rows(), t.cols())?;
        }
        let like = self.opt.state().clone();
        let step: u64 = file.meta("adam_step")?.parse().map_err(|_| SacError::Checkpoint {
            path: path.clone(),
            message: "`adam_step` in the metadata is not a count".into(),
        })?;
        let (mut m, mut v) = (Vec::new(), Vec::new());
        for (i, t) in like.m.iter().enumerate() {
            m.push(file.take(&format!("adam.m.{i}"), t.rows(), t.cols())?);
            v.push(file.take(&format!("adam.v.{i}"), t.rows(), t.cols())?);
        }
        self.opt.set_state(AdamState { step, m, v })?;
        Ok(())
    }
}

/// The diversity term as a [`RewardHook`]: labels each transition with the
/// gate's heaviest expert, stores `(s'^D, z)`, trains the discriminator, and
/// pays `w (log q_phi(z | s'^D) + ln N)`.
#[derive(Debug)]
pub struct DiversityHook {
    disc: Discriminator,
    /// Observation columns of `s^D`.
    columns: Vec<usize>,
    s_d: Vec<f32>,
    alpha: Vec<f32>,
    gate_ws: Option<GateWorkspace>,
    steps: u64,
    /// Accuracy of the last discriminator updates (exponential average).
    pub accuracy: f64,
}

impl DiversityHook {
    pub fn new(disc: Discriminator, columns: Vec<usize>) -> Result<Self, SacError> {
        if columns.len() != disc.dim {
            return Err(SacError::Env(format!(
                "diversity: {} s^D columns for a discriminator reading {}",
                columns.len(),
                disc.dim
            )));
        }
        let n = disc.experts();
        Ok(Self {
            s_d: vec![0.0; columns.len()],
            alpha: vec![0.0; n],
            disc,
            columns,
            gate_ws: None,
            steps: 0,
            accuracy: 1.0 / n as f64,
        })
    }

    pub fn discriminator(&self) -> &Discriminator {
        &self.disc
    }
}

impl RewardHook for DiversityHook {
    fn name(&self) -> &str {
        "diversity"
    }

    fn reward(&mut self, obs: &[f32], _action: &[f32], next_obs: &[f32], actor: &PolicyNet) -> Result<f64, SacError> {
        let gate = match actor {
            PolicyNet::Mela(n) => n.gate(),
            PolicyNet::Moe(n) => n.gate(),
            PolicyNet::Mlp(_) => return Err(SacError::Env("the diversity term needs a MELA or MoE actor".into())),
        };
        if gate.num_experts() != self.disc.experts() {
            return Err(SacError::Env(format!(
                "diversity: the gate weighs {} experts, the discriminator {}",
                gate.num_experts(),
                self.disc.experts()
            )));
        }
        let ws = self.gate_ws.get_or_insert_with(|| GateWorkspace::new(gate));
        gate.forward_into(obs, ws, &mut self.alpha);
        let z = (0..self.alpha.len()).max_by(|&a, &b| self.alpha[a].total_cmp(&self.alpha[b])).unwrap_or(0);
        for (dst, &c) in self.s_d.iter_mut().zip(&self.columns) {
            *dst = next_obs[c];
        }
        self.disc.push(&self.s_d, z);
        self.steps += 1;
        if self.steps.is_multiple_of(self.disc.config.update_every as u64)
            && let Some((_, acc)) = self.disc.train_step()?
        {
            self.accuracy = 0.99 * self.accuracy + 0.01 * acc;
        }
        let n = self.disc.experts() as f64;
        Ok(self.disc.config.weight * (self.disc.log_prob(&self.s_d, z) + n.ln()))
    }

    fn save(&self, dir: &Path) -> Result<(), SacError> {
        self.disc.save(dir)
    }

    fn restore(&mut self, dir: &Path) -> Result<(), SacError> {
        self.disc.restore(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. 20 against finite differences, in f64, every parameter.
    #[test]
    fn discriminator_loss_gradient_check_in_f64() {
        let net = Mlp::<f32>::new(
            MlpConfig {
                sizes: vec![3, 5, 2],
                hidden: Activation::Tanh,
                output: Activation::Identity,
                norm: Default::default(),
            },
            &mut seeded_rng(1),
        )
        .unwrap()
        .cast::<f64>();
        let x: Tensor<f64> = mes_nn::uniform(6, 3, -1.0, 1.0, &mut seeded_rng(2));
        let z = Tensor::from_fn(6, 2, |r, c| if r % 2 == c { 1.0 } else { 0.0 });
        let loss_of = |net: &Mlp<f64>| {
            let mut g = Graph::new();
            let p = g.constants(net.params());
            let (xv, zv) = (g.constant(&x), g.constant(&z));
            let l = discriminator_loss(&mut g, net, &p, xv, zv);
            g.value(l).item()
        };
        let mut g = Graph::new();
        let p = g.params(net.params());
        let (xv, zv) = (g.constant(&x), g.constant(&z));
        let l = discriminator_loss(&mut g, &net, &p, xv, zv);
        g.backward(l).unwrap();
        let grads = g.take_grads(&p);
        for (k, grad) in grads.iter().enumerate() {
            for j in 0..grad.len() {
                let (mut plus, mut minus) = (net.clone(), net.clone());
                plus.params_mut()[k].data_mut()[j] += 1e-6;
                minus.params_mut()[k].data_mut()[j] -= 1e-6;
                let numeric = (loss_of(&plus) - loss_of(&minus)) / 2e-6;
                let err = (numeric - grad.data()[j]).abs() / numeric.abs().max(1.0);
                assert!(err < 1e-6, "param {k}[{j}]: {} vs {numeric}", grad.data()[j]);
            }
        }
    }

    /// A toy of two experts: the gate picks expert 1 where x0 > 0, and
    /// expert i's next states lie around s^D = (2i - 1, 0). The
    /// discriminator learns to tell them apart (accuracy far above the 0.5
    /// of chance), and the term pays more than 0 once it does.
    #[test]
    fn the_discriminator_learns_experts_that_visit_separable_states() {
        use crate::synthesis::tests::expert;
        use crate::{ActorKind, SynthesisConfig, synthesise};
        let config = SynthesisConfig {
            kind: ActorKind::Mela { experts: 2 },
            obs_dim: 4,
            gate_inputs: vec![0],
            gate_hidden: vec![4],
        };
        let mut actor =
            synthesise(vec![expert("a", vec![0, 1], 4, 1), expert("b", vec![2, 3], 4, 2)], &config, &mut seeded_rng(3))
                .unwrap();
        let PolicyNet::Mela(mela) = &mut actor else { panic!("MELA") };
        {
            // Hidden units relu(x0) and relu(-x0), logits 10 (relu(-x0) -
            // relu(x0)) and its negative: expert 1 wherever x0 > 0.
            let mut p = mela.gate_mut().params_mut();
            p.iter_mut().for_each(|t| t.data_mut().iter_mut().for_each(|w| *w = 0.0));
            p[0].data_mut()[..2].copy_from_slice(&[1.0, -1.0]);
            p[2].data_mut()[..4].copy_from_slice(&[-10.0, 10.0, 10.0, -10.0]);
        }
        let small = DiscriminatorConfig {
            weight: 1.0,
            hidden: vec![16, 16],
            lr: 3e-3,
            batch_size: 32,
            capacity: 4000,
            update_every: 1,
        };
        let mut hook = DiversityHook::new(Discriminator::new(small, 2, 2, 4).unwrap(), vec![2, 3]).unwrap();
        let mut rng = seeded_rng(5);
        let mut late_reward = 0.0;
        for step in 0..3000 {
            let x0: f32 = rng.random_range(-1.0..1.0);
            let z = usize::from(x0 > 0.0);
            let obs = [x0, 0.0, 0.0, 0.0];
            let centre = 2.0 * z as f32 - 1.0;
            let next = [0.0, 0.0, centre + rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
            let r = hook.reward(&obs, &[0.0], &next, &actor).unwrap();
            if step >= 2500 {
                late_reward += r / 500.0;
            }
        }
        assert!(hook.accuracy > 0.9, "accuracy {}", hook.accuracy);
        assert!(late_reward > 0.5, "the term pays log q + ln 2 > 0 once the skills separate: {late_reward}");
        // Labels that say nothing about the state stay at chance.
        let mut blind = DiversityHook::new(
            Discriminator::new(DiscriminatorConfig { batch_size: 32, capacity: 4000, ..Default::default() }, 2, 2, 6)
                .unwrap(),
            vec![2, 3],
        )
        .unwrap();
        for _ in 0..1500 {
            let x0: f32 = rng.random_range(-1.0..1.0);
            let next = [0.0, 0.0, rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            blind.reward(&[x0, 0.0, 0.0, 0.0], &[0.0], &next, &actor).unwrap();
        }
        assert!(blind.accuracy < 0.65, "no separable states, accuracy {}", blind.accuracy);
    }
}
