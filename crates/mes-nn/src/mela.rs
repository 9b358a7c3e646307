//! The Multi-Expert Learning Architecture (eq. 15): the behaviour network's
//! weights `alpha` blend the experts' *parameters* into a skill-adaptive network.
//!
//! Blending per sample would materialise `B` networks. Instead, for every
//! layer `l`, `sum_i alpha_i (h W_i + b_i) = h (sum_i alpha_i W_i) + sum_i alpha_i b_i`:
//! each expert's pre-activation on the shared hidden state, then `mix`.
//! Layer 0 reads each expert's own input columns, which equals the blend
//! of the experts augmented to the union of inputs (eq. 16) with zero rows.

use crate::behaviour::{GateWorkspace, check_inputs};
use crate::graph::{Graph, Var};
use crate::init::Rng;
use crate::kernels::gemv_acc;
use crate::{BehaviourNet, Linear, Mlp, Module, MultiExpertConfig, Network, NnError, Scalar, Tensor, TensorPool};

/// A behaviour network and `N` experts of identical shape; the output is
/// that of the skill-adaptive network `S(s^E)` with parameters `sum_i alpha_i theta_i`.
#[derive(Clone, Debug, PartialEq)]
pub struct MelaNet<T = f32> {
    obs_dim: usize,
    gate: BehaviourNet<T>,
    experts: Vec<Mlp<T>>,
    expert_inputs: Vec<Vec<usize>>,
}

impl<T: Scalar> MelaNet<T> {
    /// Seeded gate and experts of the configured shapes.
    pub fn new(config: &MultiExpertConfig, rng: &mut Rng) -> Result<Self, NnError> {
        config.validate()?;
        let gate = BehaviourNet::seeded(config, rng)?;
        let experts =
            (0..config.num_experts()).map(|_| Mlp::new(config.expert.clone(), rng)).collect::<Result<_, _>>()?;
        Self::from_parts(config.obs_dim, gate, experts, config.expert_inputs.clone())
    }

    /// Builds stage 2 from pre-trained experts (augmented to one shape, eq. 16).
    pub fn from_parts(
        obs_dim: usize,
        gate: BehaviourNet<T>,
        experts: Vec<Mlp<T>>,
        expert_inputs: Vec<Vec<usize>>,
    ) -> Result<Self, NnError> {
        if experts.is_empty() || experts.len() != expert_inputs.len() || experts.len() != gate.num_experts() {
            return Err(NnError::Shape(format!(
                "MELA: {} experts, {} input lists, gate with {} outputs",
                experts.len(),
                expert_inputs.len(),
                gate.num_experts()
            )));
        }
        let first = experts[0].config();
        for (i, e) in experts.iter().enumerate() {
            if e.config() != first {
                return Err(NnError::Shape(format!(
                    "MELA blends parameters, so experts need one shape: expert 0 is {:?}, expert {i} is {:?} (augment it first)",
                    first.sizes,
                    e.config().sizes
                )));
            }
            check_inputs(&format!("expert_inputs[{i}]"), &expert_inputs[i], obs_dim, e.config().sizes[0])?;
        }
        check_inputs("gate_inputs", gate.inputs(), obs_dim, gate.mlp().config().sizes[0])?;
        Ok(Self { obs_dim, gate, experts, expert_inputs })
    }

    /// The config this network has (for files).
    pub fn config(&self) -> MultiExpertConfig {
        MultiExpertConfig {
            obs_dim: self.obs_dim,
            gate: self.gate.mlp().config().clone(),
            gate_inputs: self.gate.inputs().to_vec(),
            expert: self.experts[0].config().clone(),
            expert_inputs: self.expert_inputs.clone(),
        }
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

    fn gate_param_count(&self) -> usize {
        2 * self.gate.mlp().layers().len()
    }

    /// The forward pass returning `(alpha, output)`, so callers can log which expert acts.
    pub fn forward_with_gate(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var) -> (Var, Var) {
        let ng = self.gate_param_count();
        let ne = 2 * self.experts[0].layers().len();
        assert_eq!(params.len(), ng + ne * self.experts.len(), "MelaNet::forward: wrong number of param vars");
        let alpha = self.gate.forward(g, &params[..ng], x);
        let expert_params = |i: usize| &params[ng + i * ne..ng + (i + 1) * ne];
        let inputs: Vec<Var> = self.expert_inputs.iter().map(|idx| g.gather_cols(x, idx)).collect();
        let mut h = None;
        for l in 0..self.experts[0].layers().len() {
            let z: Vec<Var> = (0..self.experts.len())
                .map(|i| {
                    let p = expert_params(i);
                    Linear::forward(g, p[2 * l], p[2 * l + 1], h.unwrap_or(inputs[i]))
                })
                .collect();
            let blended = g.mix(alpha, &z);
            h = Some(self.experts[0].activation(l).apply_graph(g, blended));
        }
        (alpha, h.expect("at least one layer"))
    }

    pub fn cast<U: Scalar>(&self) -> MelaNet<U> {
        MelaNet {
            obs_dim: self.obs_dim,
            gate: self.gate.cast(),
            experts: self.experts.iter().map(Mlp::cast).collect(),
            expert_inputs: self.expert_inputs.clone(),
        }
    }
}

impl<T: Scalar> Module<T> for MelaNet<T> {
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

impl<T: Scalar> Network<T> for MelaNet<T> {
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

/// Preallocated buffers for [`MelaNet::forward_into`].
#[derive(Clone, Debug)]
pub struct MelaWorkspace {
    gate: GateWorkspace,
    alpha: Vec<f32>,
    inputs: Vec<f32>,
    h: Vec<f32>,
    z: Vec<f32>,
}

impl MelaWorkspace {
    pub fn new(net: &MelaNet<f32>) -> Self {
        let cfg = net.experts[0].config();
        let width = cfg.max_width();
        Self {
            gate: GateWorkspace::new(&net.gate),
            alpha: vec![0.0; net.experts.len()],
            inputs: vec![0.0; cfg.sizes[0] * net.experts.len()],
            h: vec![0.0; width],
            z: vec![0.0; width],
        }
    }

    /// The blending weights of the last [`MelaNet::forward_into`].
    pub fn alpha(&self) -> &[f32] {
        &self.alpha
    }
}

impl MelaNet<f32> {
    /// Batch-1 inference without allocation: `out = S(x)` with `alpha = B(x)`
    /// left in [`MelaWorkspace::alpha`].
    pub fn forward_into(&self, x: &[f32], ws: &mut MelaWorkspace, out: &mut [f32]) {
        assert_eq!(x.len(), self.obs_dim, "MelaNet::forward_into: observation width");
        self.gate.forward_into(x, &mut ws.gate, &mut ws.alpha);
        let in0 = self.experts[0].config().sizes[0];
        for (i, idx) in self.expert_inputs.iter().enumerate() {
            for (dst, &c) in ws.inputs[i * in0..(i + 1) * in0].iter_mut().zip(idx) {
                *dst = x[c];
            }
        }
        let mut width = in0;
        let layers = self.experts[0].layers().len();
        for l in 0..layers {
            let n = self.experts[0].layers()[l].fan_out();
            let z = &mut ws.z[..n];
            z.fill(0.0);
            for (i, e) in self.experts.iter().enumerate() {
                let layer = &e.layers()[l];
                let a = ws.alpha[i];
                crate::kernels::axpy(z, layer.bias.data(), a);
                let input = if l == 0 { &ws.inputs[i * in0..(i + 1) * in0] } else { &ws.h[..width] };
                gemv_acc(z, input, layer.weight.data(), a);
            }
            self.experts[0].activation(l).apply_in_place(z);
            std::mem::swap(&mut ws.h, &mut ws.z);
            width = n;
        }
        out.copy_from_slice(&ws.h[..width]);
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
