//! Mixture of Experts (eq. 17): the behaviour network's weights blend the
//! experts' *actions*, `a = sum_i alpha_i a_i`. Unlike MELA, experts may
//! differ in hidden sizes; they must agree on the output width.
//!
//! For a tanh-squashed Gaussian actor (outputs `[mu, log_std]`) the action
//! is `tanh(mu)`, so eq. 17 blends `tanh(mu_i)`, not `mu_i`: see
//! [`MoeBlend::SquashedGaussian`].

use crate::behaviour::{GateWorkspace, check_inputs};
use crate::graph::{Graph, Var};
use crate::init::Rng;
use serde::{Deserialize, Serialize};

use crate::{BehaviourNet, Mlp, MlpWorkspace, Module, MultiExpertConfig, Network, NnError, Scalar, Tensor, TensorPool};

/// What the gate's weights blend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MoeBlend {
    /// The experts' raw outputs: `y = sum_i alpha_i y_i`. For a squashed
    /// Gaussian actor this blends pre-squash means, `tanh(sum_i alpha_i
    /// mu_i)` (this project's first MoE; kept as a named variant).
    #[default]
    Outputs,
    /// Eq. 17 for outputs laid out `[mu, log_std]` (`2 d` columns): the
    /// mean action is `m = sum_i alpha_i tanh(mu_i)`, and the output is
    /// `[atanh(m), sum_i alpha_i log_std_i]` (`m` clamped to `1 - 1e-6`).
    /// A tanh-squashed Gaussian on that output has the deterministic action
    /// `tanh(atanh(m)) = m` of eq. 17, and the exact log-probability of the
    /// action it samples (one Gaussian, not a sum of the experts' samples,
    /// whose density has no closed form).
    SquashedGaussian,
}

/// `|m|` is clamped below this before `atanh`.
const ATANH_LIMIT: f64 = 1.0 - 1e-6;

/// A behaviour network and `N` experts whose outputs it blends.
#[derive(Clone, Debug, PartialEq)]
pub struct MoeNet<T = f32> {
    obs_dim: usize,
    gate: BehaviourNet<T>,
    experts: Vec<Mlp<T>>,
    expert_inputs: Vec<Vec<usize>>,
    blend: MoeBlend,
}

impl<T: Scalar> MoeNet<T> {
    pub fn new(config: &MultiExpertConfig, rng: &mut Rng) -> Result<Self, NnError> {
        config.validate()?;
        let gate = BehaviourNet::seeded(config, rng)?;
        let experts =
            (0..config.num_experts()).map(|_| Mlp::new(config.expert.clone(), rng)).collect::<Result<_, _>>()?;
        Self::from_parts(config.obs_dim, gate, experts, config.expert_inputs.clone())
    }

    pub fn from_parts(
        obs_dim: usize,
        gate: BehaviourNet<T>,
        experts: Vec<Mlp<T>>,
        expert_inputs: Vec<Vec<usize>>,
    ) -> Result<Self, NnError> {
        if experts.is_empty() || experts.len() != expert_inputs.len() || experts.len() != gate.num_experts() {
            return Err(NnError::Shape(format!(
                "MoE: {} experts, {} input lists, gate with {} outputs",
                experts.len(),
                expert_inputs.len(),
                gate.num_experts()
            )));
        }
        let out = experts[0].output_dim();
        for (i, e) in experts.iter().enumerate() {
            if e.output_dim() != out {
                return Err(NnError::Shape(format!(
                    "MoE: expert 0 outputs {out}, expert {i} outputs {}",
                    e.output_dim()
                )));
            }
            check_inputs(&format!("expert_inputs[{i}]"), &expert_inputs[i], obs_dim, e.input_dim())?;
        }
        check_inputs("gate_inputs", gate.inputs(), obs_dim, gate.mlp().config().sizes[0])?;
        Ok(Self { obs_dim, gate, experts, expert_inputs, blend: MoeBlend::Outputs })
    }

    /// The same net blending as `blend` says; `SquashedGaussian` needs an
    /// even output width.
    pub fn with_blend(mut self, blend: MoeBlend) -> Result<Self, NnError> {
        if blend == MoeBlend::SquashedGaussian && !self.output_dim().is_multiple_of(2) {
            return Err(NnError::Shape(format!(
                "MoE squashed_gaussian blend: {} outputs are not [mu, log_std] pairs",
                self.output_dim()
            )));
        }
        self.blend = blend;
        Ok(self)
    }

    pub fn blend(&self) -> MoeBlend {
        self.blend
    }

    pub fn gate(&self) -> &BehaviourNet<T> {
        &self.gate
    }

    /// The behaviour network, to fit it on its own (a warm start).
    pub fn gate_mut(&mut self) -> &mut BehaviourNet<T> {
        &mut self.gate
    }

    pub fn experts(&self) -> &[Mlp<T>] {
        &self.experts
    }

    pub fn expert_inputs(&self) -> &[Vec<usize>] {
        &self.expert_inputs
    }

    /// `(alpha, a)` on the tape.
    pub fn forward_with_gate(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var) -> (Var, Var) {
        let ng = 2 * self.gate.mlp().layers().len();
        assert_eq!(params.len(), self.params_len(), "MoeNet::forward: wrong number of param vars");
        let alpha = self.gate.forward(g, &params[..ng], x);
        let mut offset = ng;
        let actions: Vec<Var> = self
            .experts
            .iter()
            .zip(&self.expert_inputs)
            .map(|(e, idx)| {
                let n = 2 * e.layers().len();
                let s = g.gather_cols(x, idx);
                let a = e.forward(g, &params[offset..offset + n], s);
                offset += n;
                a
            })
            .collect();
        let y = match self.blend {
            MoeBlend::Outputs => g.mix(alpha, &actions),
            MoeBlend::SquashedGaussian => {
                let d = self.output_dim() / 2;
                let (mut means, mut log_stds) = (Vec::new(), Vec::new());
                for &a in &actions {
                    let mu = g.slice_cols(a, 0, d);
                    means.push(g.tanh(mu));
                    log_stds.push(g.slice_cols(a, d, 2 * d));
                }
                let m = g.mix(alpha, &means);
                let limit = T::from_f64(ATANH_LIMIT);
                let m = g.clamp(m, T::ZERO - limit, limit);
                // atanh(m) = (ln(1 + m) - ln(1 - m)) / 2
                let one_plus = g.add_scalar(m, T::ONE);
                let ln_plus = g.log(one_plus);
                let neg = g.neg(m);
                let one_minus = g.add_scalar(neg, T::ONE);
                let ln_minus = g.log(one_minus);
                let diff = g.sub(ln_plus, ln_minus);
                let mu = g.scale(diff, T::from_f64(0.5));
                let log_std = g.mix(alpha, &log_stds);
                g.concat(&[mu, log_std])
            }
        };
        (alpha, y)
    }

    fn params_len(&self) -> usize {
        2 * self.gate.mlp().layers().len() + self.experts.iter().map(|e| 2 * e.layers().len()).sum::<usize>()
    }

    pub fn cast<U: Scalar>(&self) -> MoeNet<U> {
        MoeNet {
            obs_dim: self.obs_dim,
            gate: self.gate.cast(),
            experts: self.experts.iter().map(Mlp::cast).collect(),
            expert_inputs: self.expert_inputs.clone(),
            blend: self.blend,
        }
    }
}

impl<T: Scalar> Module<T> for MoeNet<T> {
    fn params(&self) -> Vec<&Tensor<T>> {
        let mut p = self.gate.params();
        p.extend(self.experts.iter().flat_map(|e| e.params()));
        p
    }

    fn params_mut(&mut self) -> Vec<&mut Tensor<T>> {
        let mut p = self.gate.params_mut();
        p.extend(self.experts.iter_mut().flat_map(|e| e.params_mut()));
        p
    }

    fn param_names(&self) -> Vec<String> {
        let mut names = self.gate.param_names();
        for (i, e) in self.experts.iter().enumerate() {
            names.extend(e.param_names().into_iter().map(|n| format!("expert.{i}.{n}")));
        }
        names
    }
}

impl<T: Scalar> Network<T> for MoeNet<T> {
    fn input_dim(&self) -> usize {
        self.obs_dim
    }

    fn output_dim(&self) -> usize {
        self.experts[0].output_dim()
    }

    fn forward(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var) -> Var {
        self.forward_with_gate(g, params, x).1
    }
}

/// Preallocated buffers for [`MoeNet::forward_into`].
#[derive(Clone, Debug)]
pub struct MoeWorkspace {
    gate: GateWorkspace,
    alpha: Vec<f32>,
    input: Vec<f32>,
    action: Vec<f32>,
    experts: Vec<MlpWorkspace>,
}

impl MoeWorkspace {
    pub fn new(net: &MoeNet<f32>) -> Self {
        let widest_input = net.experts.iter().map(|e| e.input_dim()).max().unwrap_or(0);
        Self {
            gate: GateWorkspace::new(&net.gate),
            alpha: vec![0.0; net.experts.len()],
            input: vec![0.0; widest_input],
            action: vec![0.0; net.output_dim()],
            experts: net.experts.iter().map(|e| MlpWorkspace::new(e.config())).collect(),
        }
    }

    /// The blending weights of the last [`MoeNet::forward_into`].
    pub fn alpha(&self) -> &[f32] {
        &self.alpha
    }
}

impl MoeNet<f32> {
    /// Batch-1 inference without allocation.
    pub fn forward_into(&self, x: &[f32], ws: &mut MoeWorkspace, out: &mut [f32]) {
        assert_eq!(x.len(), self.obs_dim, "MoeNet::forward_into: observation width");
        self.gate.forward_into(x, &mut ws.gate, &mut ws.alpha);
        out.fill(0.0);
        for (i, (e, idx)) in self.experts.iter().zip(&self.expert_inputs).enumerate() {
            let input = &mut ws.input[..idx.len()];
            for (dst, &c) in input.iter_mut().zip(idx) {
                *dst = x[c];
            }
            e.forward_into(input, &mut ws.experts[i], &mut ws.action);
            if self.blend == MoeBlend::SquashedGaussian {
                let d = ws.action.len() / 2;
                ws.action[..d].iter_mut().for_each(|mu| *mu = mu.tanh());
            }
            crate::kernels::axpy(out, &ws.action, ws.alpha[i]);
        }
        if self.blend == MoeBlend::SquashedGaussian {
            let d = out.len() / 2;
            let limit = ATANH_LIMIT as f32;
            out[..d].iter_mut().for_each(|m| *m = m.clamp(-limit, limit).atanh());
        }
    }

    /// Batched inference without gradients: the outputs and the blending
    /// weights. Intermediate buffers come from and return to `pool`.
    pub fn forward_batch(&self, x: &Tensor<f32>, pool: &mut TensorPool<f32>) -> (Tensor<f32>, Tensor<f32>) {
        let mut g = Graph::with_pool(std::mem::take(pool));
        let p = g.constants(self.params());
        let xv = g.constant(x);
        let (alpha, y) = self.forward_with_gate(&mut g, &p, xv);
        let result = (g.value(y).clone(), g.value(alpha).clone());
        *pool = g.into_pool();
        result
    }
}

#[cfg(test)]
mod tests;
