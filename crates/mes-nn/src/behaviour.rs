//! The behaviour (gating) network `B(s^B)` and the config shared by both
//! ways of synthesising experts (MELA, eq. 15, and MoE, eq. 17).

use serde::{Deserialize, Serialize};

use crate::graph::{Graph, Var};
use crate::init::Rng;
use crate::ops::softmax::softmax_row;
use crate::{Mlp, MlpConfig, MlpWorkspace, Module, NnError, Scalar, Tensor};

/// Shape of a multi-expert network: a gate and `N` experts, each reading
/// its own columns of an observation `obs_dim` wide.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultiExpertConfig {
    /// Width of the full observation (the catalogue of state variables).
    pub obs_dim: usize,
    /// The behaviour network: `sizes[0] == gate_inputs.len()`, last size = number of experts.
    pub gate: MlpConfig,
    /// Observation columns the behaviour state `s^B` is made of.
    pub gate_inputs: Vec<usize>,
    /// Every expert's shape: `sizes[0]` equals each `expert_inputs[i].len()`.
    pub expert: MlpConfig,
    /// Observation columns of each expert's state `s^E_i`.
    pub expert_inputs: Vec<Vec<usize>>,
}

fn config_error(field: &str, value: impl std::fmt::Debug, reason: &str) -> NnError {
    NnError::Config { field: field.into(), value: format!("{value:?}"), reason: reason.into() }
}

/// Checks an index list against the observation width and the layer it feeds.
pub(crate) fn check_inputs(field: &str, inputs: &[usize], obs_dim: usize, width: usize) -> Result<(), NnError> {
    if let Some(&bad) = inputs.iter().find(|&&i| i >= obs_dim) {
        return Err(config_error(field, bad, &format!("column out of an observation {obs_dim} wide")));
    }
    if inputs.len() != width {
        return Err(config_error(field, inputs.len(), &format!("the network's input layer is {width} wide")));
    }
    Ok(())
}

impl MultiExpertConfig {
    /// The paper's sizes (section 5.1): gate and `experts` experts of
    /// 256x256 ReLU, all reading the whole `obs_dim`-wide observation.
    pub fn paper(obs_dim: usize, experts: usize, output: usize) -> Self {
        Self {
            obs_dim,
            gate: MlpConfig::paper(obs_dim, experts),
            gate_inputs: (0..obs_dim).collect(),
            expert: MlpConfig::paper(obs_dim, output),
            expert_inputs: vec![(0..obs_dim).collect(); experts],
        }
    }

    pub fn num_experts(&self) -> usize {
        self.expert_inputs.len()
    }

    pub fn validate(&self) -> Result<(), NnError> {
        self.gate.validate()?;
        self.expert.validate()?;
        // MELA blends parameters layer by layer and MoE blends outputs of
        // plain maps; neither has a rule for a norm's gain and offset.
        for (field, c) in [("gate.norm", &self.gate), ("expert.norm", &self.expert)] {
            if !c.norm.is_none() {
                return Err(config_error(field, c.norm, "gate and experts are plain MLPs (norms are for critics)"));
            }
        }
        if self.expert_inputs.is_empty() {
            return Err(config_error("expert_inputs", 0, "needs at least one expert"));
        }
        let n = *self.gate.sizes.last().expect("validated");
        if n != self.num_experts() {
            return Err(config_error(
                "gate.sizes",
                &self.gate.sizes,
                &format!("the gate must output one weight per expert ({})", self.num_experts()),
            ));
        }
        check_inputs("gate_inputs", &self.gate_inputs, self.obs_dim, self.gate.sizes[0])?;
        for (i, inputs) in self.expert_inputs.iter().enumerate() {
            check_inputs(&format!("expert_inputs[{i}]"), inputs, self.obs_dim, self.expert.sizes[0])?;
        }
        Ok(())
    }
}

/// `alpha = softmax(B(s^B))`: one blending weight per expert, summing to 1.
#[derive(Clone, Debug, PartialEq)]
pub struct BehaviourNet<T = f32> {
    mlp: Mlp<T>,
    inputs: Vec<usize>,
}

impl<T: Scalar> BehaviourNet<T> {
    /// A gate reading observation columns `inputs` through `mlp` (whose
    /// output activation must be identity: the softmax is added here).
    pub fn new(mlp: Mlp<T>, inputs: Vec<usize>, obs_dim: usize) -> Result<Self, NnError> {
        check_inputs("gate_inputs", &inputs, obs_dim, mlp.config().sizes[0])?;
        if mlp.config().output != crate::Activation::Identity {
            return Err(config_error("gate.output", mlp.config().output, "the gate's logits must be linear"));
        }
        Ok(Self { mlp, inputs })
    }

    pub(crate) fn seeded(config: &MultiExpertConfig, rng: &mut Rng) -> Result<Self, NnError> {
        Self::new(Mlp::new(config.gate.clone(), rng)?, config.gate_inputs.clone(), config.obs_dim)
    }

    pub fn mlp(&self) -> &Mlp<T> {
        &self.mlp
    }

    pub fn inputs(&self) -> &[usize] {
        &self.inputs
    }

    pub fn num_experts(&self) -> usize {
        *self.mlp.config().sizes.last().expect("validated")
    }

    /// `alpha` (`B x N`) on the tape; `params` are the gate's vars.
    pub fn forward(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var) -> Var {
        use crate::Network;
        let s_b = g.gather_cols(x, &self.inputs);
        let logits = self.mlp.forward(g, params, s_b);
        g.softmax(logits)
    }

    pub(crate) fn cast<U: Scalar>(&self) -> BehaviourNet<U> {
        BehaviourNet { mlp: self.mlp.cast(), inputs: self.inputs.clone() }
    }
}

impl<T: Scalar> Module<T> for BehaviourNet<T> {
    fn params(&self) -> Vec<&Tensor<T>> {
        self.mlp.params()
    }

    fn params_mut(&mut self) -> Vec<&mut Tensor<T>> {
        self.mlp.params_mut()
    }

    fn param_names(&self) -> Vec<String> {
        self.mlp.param_names().into_iter().map(|n| format!("gate.{n}")).collect()
    }
}

/// Buffers for [`BehaviourNet::forward_into`].
#[derive(Clone, Debug)]
pub struct GateWorkspace {
    input: Vec<f32>,
    logits: Vec<f32>,
    mlp: MlpWorkspace,
}

impl GateWorkspace {
    pub fn new(gate: &BehaviourNet<f32>) -> Self {
        Self {
            input: vec![0.0; gate.inputs.len()],
            logits: vec![0.0; gate.num_experts()],
            mlp: MlpWorkspace::new(gate.mlp.config()),
        }
    }
}

impl BehaviourNet<f32> {
    /// Batch-1 `alpha` without allocation.
    pub fn forward_into(&self, x: &[f32], ws: &mut GateWorkspace, alpha: &mut [f32]) {
        for (dst, &i) in ws.input.iter_mut().zip(&self.inputs) {
            *dst = x[i];
        }
        self.mlp.forward_into(&ws.input, &mut ws.mlp, &mut ws.logits);
        softmax_row(&ws.logits, alpha);
    }
}
