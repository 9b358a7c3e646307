//! The multi-layer perceptron: every expert, critic and gate in mes.

use serde::{Deserialize, Serialize};

use crate::graph::{Graph, Var};
use crate::init::Rng;
use crate::kernels::gemv_acc;
use crate::{LayerNorm, Linear, Module, Network, NnError, Norm, RunningStats, Scalar, Tensor, TensorPool};

/// Element-wise activation of a layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Identity,
    Relu,
    Tanh,
}

impl Activation {
    pub(crate) fn apply_graph<T: Scalar>(self, g: &mut Graph<'_, T>, x: Var) -> Var {
        match self {
            Activation::Identity => x,
            Activation::Relu => g.relu(x),
            Activation::Tanh => g.tanh(x),
        }
    }

    pub(crate) fn apply_in_place(self, x: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => x.iter_mut().for_each(|v| *v = v.max(0.0)),
            Activation::Tanh => x.iter_mut().for_each(|v| *v = v.tanh()),
        }
    }
}

/// Shape of an MLP: `sizes = [in, hidden.., out]` (the paper: `[n, 256, 256, m]`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    pub sizes: Vec<usize>,
    /// Activation after every hidden layer.
    pub hidden: Activation,
    /// Activation after the last layer (`identity` for critics and gates).
    #[serde(default = "identity")]
    pub output: Activation,
    /// Normalisation of every hidden layer before its activation (none in
    /// the paper; left out of files when none, so older files read alike).
    #[serde(default, skip_serializing_if = "Norm::is_none")]
    pub norm: Norm,
}

fn identity() -> Activation {
    Activation::Identity
}

impl MlpConfig {
    /// `[input, 256, 256, output]` with ReLU, as every network in the paper (section 5.1).
    pub fn paper(input: usize, output: usize) -> Self {
        Self {
            sizes: vec![input, 256, 256, output],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Norm::None,
        }
    }

    pub fn validate(&self) -> Result<(), NnError> {
        if self.sizes.len() < 2 {
            return Err(NnError::Config {
                field: "sizes".into(),
                value: format!("{:?}", self.sizes),
                reason: "needs at least an input and an output size".into(),
            });
        }
        if let Some(i) = self.sizes.iter().position(|&s| s == 0) {
            return Err(NnError::Config {
                field: format!("sizes[{i}]"),
                value: "0".into(),
                reason: "layer sizes must be positive".into(),
            });
        }
        Ok(())
    }

    /// Widest layer, for workspace sizing.
    pub fn max_width(&self) -> usize {
        self.sizes.iter().copied().max().unwrap_or(0)
    }
}

/// A stack of [`Linear`] layers with activations, and with
/// [`MlpConfig::norm`] a [`LayerNorm`] between each hidden layer's linear
/// map and its activation.
///
/// Parameters: every layer's weight and bias in order, then (if normed)
/// every hidden layer's gain and offset, so `2 l` and `2 l + 1` stay the
/// vars of layer `l` whether or not the network is normed.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp<T = f32> {
    config: MlpConfig,
    layers: Vec<Linear<T>>,
    norms: Vec<LayerNorm<T>>,
    /// A batch renorm's running statistics per hidden layer (else empty).
    running: Vec<RunningStats<T>>,
}

fn hidden_widths(config: &MlpConfig) -> &[usize] {
    &config.sizes[1..config.sizes.len() - 1]
}

/// The widths the norms see: a layer norm each hidden layer's map (before
/// its activation); a batch renorm each layer's input, the observation and
/// every hidden activation (sb3-contrib's CrossQ: before every linear map).
fn norm_widths(config: &MlpConfig) -> &[usize] {
    match config.norm {
        Norm::None => &[],
        Norm::Layer => hidden_widths(config),
        Norm::BatchRenorm => &config.sizes[..config.sizes.len() - 1],
    }
}

fn norms_for<T: Scalar>(config: &MlpConfig) -> Vec<LayerNorm<T>> {
    norm_widths(config).iter().map(|&w| LayerNorm::new(w)).collect()
}

fn running_for<T: Scalar>(config: &MlpConfig) -> Vec<RunningStats<T>> {
    match config.norm {
        Norm::BatchRenorm => norm_widths(config).iter().map(|&w| RunningStats::new(w)).collect(),
        Norm::None | Norm::Layer => Vec::new(),
    }
}

impl<T: Scalar> Mlp<T> {
    /// A seeded, PyTorch-like initialised network (norms at gain 1, offset
    /// 0: they draw nothing, so the layers get the un-normed net's weights).
    pub fn new(config: MlpConfig, rng: &mut Rng) -> Result<Self, NnError> {
        config.validate()?;
        let layers = config.sizes.windows(2).map(|w| Linear::new(w[0], w[1], rng)).collect();
        let (norms, running) = (norms_for(&config), running_for(&config));
        Ok(Self { config, layers, norms, running })
    }

    /// An all-zero network of this shape (norms at gain 1, offset 0).
    pub fn zeros(config: MlpConfig) -> Result<Self, NnError> {
        config.validate()?;
        let layers = config.sizes.windows(2).map(|w| Linear::zeros(w[0], w[1])).collect();
        let (norms, running) = (norms_for(&config), running_for(&config));
        Ok(Self { config, layers, norms, running })
    }

    /// The gains and offsets of the hidden layers' norms (empty without a
    /// norm).
    pub fn norms(&self) -> &[LayerNorm<T>] {
        &self.norms
    }

    /// The running statistics of a batch-renormed net's hidden layers.
    pub fn running_stats(&self) -> &[RunningStats<T>] {
        &self.running
    }

    pub fn running_stats_mut(&mut self) -> &mut [RunningStats<T>] {
        &mut self.running
    }

    /// Training mode of a batch-renormed net ([`Norm::BatchRenorm`]): the
    /// batch statistics normalise each layer's input (renormalised towards
    /// the running ones when `correct`). Returns the output and each norm's
    /// node, for [`Mlp::absorb_batch_stats`]. Any other net: its forward.
    pub fn forward_train(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var, correct: bool) -> (Var, Vec<Var>) {
        if self.config.norm != Norm::BatchRenorm {
            return (self.forward(g, params, x), Vec::new());
        }
        let mut h = x;
        let mut nodes = Vec::with_capacity(self.running.len());
        for l in 0..self.layers.len() {
            let (gain, offset) = self.norm_vars(params, l).expect("a batch renorm before every layer");
            h = g.batch_renorm_train(h, gain, offset, self.running[l].view(), correct);
            nodes.push(h);
            let z = Linear::forward(g, params[2 * l], params[2 * l + 1], h);
            h = self.activation(l).apply_graph(g, z);
        }
        (h, nodes)
    }

    /// The batch mean and variance of each norm node of a
    /// [`Mlp::forward_train`], copied out (the tape borrows the net).
    pub fn batch_stats(g: &Graph<'_, T>, nodes: &[Var]) -> Vec<(Vec<T>, Vec<T>)> {
        nodes
            .iter()
            .map(|&n| {
                let (mean, var) = g.batch_stats(n).expect("a batch_renorm_train node");
                (mean.to_vec(), var.to_vec())
            })
            .collect()
    }

    /// Folds [`Mlp::batch_stats`] into the running statistics:
    /// `running += momentum (batch - running)`.
    pub fn absorb_batch_stats(&mut self, stats: &[(Vec<T>, Vec<T>)], momentum: T) {
        assert_eq!(stats.len(), self.running.len(), "absorb_batch_stats: one entry per normed layer");
        for (r, (mean, var)) in self.running.iter_mut().zip(stats) {
            r.absorb(mean, var, momentum);
        }
    }

    pub fn norms_mut(&mut self) -> &mut [LayerNorm<T>] {
        &mut self.norms
    }

    /// What follows layer `l`'s linear map `z` on the tape: its norm (a
    /// normed hidden layer) and its activation. `params` are the whole
    /// network's vars.
    /// (A batch renorm comes before the map: see [`Mlp::forward`].)
    pub fn after_linear(&self, g: &mut Graph<'_, T>, params: &[Var], l: usize, z: Var) -> Var {
        let z = match (self.norm_vars(params, l), self.config.norm) {
            (Some((gain, offset)), Norm::Layer) => LayerNorm::forward(g, gain, offset, z),
            _ => z,
        };
        self.activation(l).apply_graph(g, z)
    }

    fn norm_vars(&self, params: &[Var], l: usize) -> Option<(Var, Var)> {
        (l < self.norms.len()).then(|| {
            let at = 2 * self.layers.len() + 2 * l;
            (params[at], params[at + 1])
        })
    }

    /// Wraps given layers, checking that consecutive sizes fit.
    pub fn from_layers(config: MlpConfig, layers: Vec<Linear<T>>) -> Result<Self, NnError> {
        config.validate()?;
        let fits = layers.len() + 1 == config.sizes.len()
            && layers
                .iter()
                .zip(config.sizes.windows(2))
                .all(|(l, w)| l.weight.shape() == (w[0], w[1]) && l.bias.shape() == (1, w[1]));
        if !fits {
            return Err(NnError::Shape(format!("layers do not match sizes {:?}", config.sizes)));
        }
        let (norms, running) = (norms_for(&config), running_for(&config));
        Ok(Self { config, layers, norms, running })
    }

    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    pub fn layers(&self) -> &[Linear<T>] {
        &self.layers
    }

    pub fn layers_mut(&mut self) -> &mut [Linear<T>] {
        &mut self.layers
    }

    /// Activation after layer `l`.
    pub fn activation(&self, l: usize) -> Activation {
        if l + 1 == self.layers.len() { self.config.output } else { self.config.hidden }
    }

    /// Converts the element type (f32 nets to f64 for gradient checks).
    pub fn cast<U: Scalar>(&self) -> Mlp<U> {
        let layers = self.layers.iter().map(|l| Linear { weight: l.weight.cast(), bias: l.bias.cast() }).collect();
        let norms = self.norms.iter().map(|n| LayerNorm { gain: n.gain.cast(), offset: n.offset.cast() }).collect();
        let running = self.running.iter().map(|r| RunningStats { mean: r.mean.cast(), var: r.var.cast() }).collect();
        Mlp { config: self.config.clone(), layers, norms, running }
    }
}

impl<T: Scalar> Module<T> for Mlp<T> {
    fn params(&self) -> Vec<&Tensor<T>> {
        let linear = self.layers.iter().flat_map(|l| [&l.weight, &l.bias]);
        linear.chain(self.norms.iter().flat_map(|n| [&n.gain, &n.offset])).collect()
    }

    fn params_mut(&mut self) -> Vec<&mut Tensor<T>> {
        let linear = self.layers.iter_mut().flat_map(|l| [&mut l.weight, &mut l.bias]);
        linear.chain(self.norms.iter_mut().flat_map(|n| [&mut n.gain, &mut n.offset])).collect()
    }

    fn param_names(&self) -> Vec<String> {
        let linear = (0..self.layers.len()).flat_map(|l| [format!("layers.{l}.weight"), format!("layers.{l}.bias")]);
        let norms = (0..self.norms.len()).flat_map(|l| [format!("norms.{l}.weight"), format!("norms.{l}.bias")]);
        linear.chain(norms).collect()
    }

    fn buffers(&self) -> Vec<&Tensor<T>> {
        self.running.iter().flat_map(|r| [&r.mean, &r.var]).collect()
    }

    fn buffer_names(&self) -> Vec<String> {
        (0..self.running.len())
            .flat_map(|l| [format!("norms.{l}.running_mean"), format!("norms.{l}.running_var")])
            .collect()
    }

    fn state_mut(&mut self) -> Vec<&mut Tensor<T>> {
        let linear = self.layers.iter_mut().flat_map(|l| [&mut l.weight, &mut l.bias]);
        let norms = self.norms.iter_mut().flat_map(|n| [&mut n.gain, &mut n.offset]);
        let running = self.running.iter_mut().flat_map(|r| [&mut r.mean, &mut r.var]);
        linear.chain(norms).chain(running).collect()
    }
}

impl<T: Scalar> Network<T> for Mlp<T> {
    fn input_dim(&self) -> usize {
        self.config.sizes[0]
    }

    fn output_dim(&self) -> usize {
        *self.config.sizes.last().expect("validated")
    }

    fn forward(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var) -> Var {
        let expected = 2 * (self.layers.len() + self.norms.len());
        assert_eq!(params.len(), expected, "Mlp::forward: wrong number of param vars");
        let mut h = x;
        // In bf16 a ReLU layer is one fused op (the same bits, one pass
        // fewer); f32 keeps its tape as it was. A normed layer's ReLU
        // follows its norm, so it is not fused.
        let fuse = g.precision() == crate::Precision::Bf16;
        let layer_normed = self.config.norm == Norm::Layer;
        for l in 0..self.layers.len() {
            let (w, b) = (params[2 * l], params[2 * l + 1]);
            if let (Norm::BatchRenorm, Some((gain, offset))) = (self.config.norm, self.norm_vars(params, l)) {
                // Evaluation mode: the running statistics, before the map.
                h = g.batch_renorm_eval(h, gain, offset, self.running[l].view());
            }
            h = match self.activation(l) {
                Activation::Relu if fuse && !(layer_normed && l < self.norms.len()) => g.linear_relu(h, w, b),
                _ => {
                    let z = Linear::forward(g, w, b, h);
                    self.after_linear(g, params, l, z)
                }
            };
        }
        h
    }
}

/// Preallocated buffers for [`Mlp::forward_into`].
#[derive(Clone, Debug)]
pub struct MlpWorkspace {
    a: Vec<f32>,
    b: Vec<f32>,
    /// A normed layer's scratch row (empty without norms).
    c: Vec<f32>,
}

impl MlpWorkspace {
    pub fn new(config: &MlpConfig) -> Self {
        let w = config.max_width();
        let c = if config.norm.is_none() { Vec::new() } else { vec![0.0; w] };
        Self { a: vec![0.0; w], b: vec![0.0; w], c }
    }
}

impl Mlp<f32> {
    /// Batch-1 inference without allocation: `out = net(x)`.
    ///
    /// # Panics
    /// If `x`, `out` or `ws` do not fit this network.
    pub fn forward_into(&self, x: &[f32], ws: &mut MlpWorkspace, out: &mut [f32]) {
        assert_eq!(x.len(), self.input_dim(), "Mlp::forward_into: input width");
        assert_eq!(out.len(), self.output_dim(), "Mlp::forward_into: output width");
        let MlpWorkspace { a, b, c } = ws;
        assert!(self.norms.is_empty() || c.len() >= a.len(), "Mlp::forward_into: a workspace made without norms");
        a[..x.len()].copy_from_slice(x);
        let mut width = x.len();
        for (l, layer) in self.layers.iter().enumerate() {
            if let (Some(norm), Some(run)) = (self.norms.get(l), self.running.get(l)) {
                run.apply_in_place(norm.gain.data(), norm.offset.data(), &mut a[..width]);
            }
            let n = layer.fan_out();
            let y = &mut b[..n];
            y.copy_from_slice(layer.bias.data());
            gemv_acc(y, &a[..width], layer.weight.data(), 1.0);
            if let (Some(norm), None) = (self.norms.get(l), self.running.get(l)) {
                norm.apply_in_place(y, c);
            }
            self.activation(l).apply_in_place(y);
            std::mem::swap(a, b);
            width = n;
        }
        out.copy_from_slice(&a[..width]);
    }

    /// Every layer's output after its activation, concatenated (hidden
    /// layers, then the output): what the t-SNE analysis of section 6
    /// embeds. Allocates; not for control loops.
    pub fn activations(&self, x: &[f32]) -> Vec<f32> {
        assert_eq!(x.len(), self.input_dim(), "Mlp::activations: input width");
        let mut h = x.to_vec();
        let mut all = Vec::new();
        for (l, layer) in self.layers.iter().enumerate() {
            if let (Some(norm), Some(run)) = (self.norms.get(l), self.running.get(l)) {
                run.apply_in_place(norm.gain.data(), norm.offset.data(), &mut h);
            }
            let mut y = layer.bias.data().to_vec();
            gemv_acc(&mut y, &h, layer.weight.data(), 1.0);
            if let (Some(norm), None) = (self.norms.get(l), self.running.get(l)) {
                let mut scratch = vec![0.0; y.len()];
                norm.apply_in_place(&mut y, &mut scratch);
            }
            self.activation(l).apply_in_place(&mut y);
            all.extend_from_slice(&y);
            h = y;
        }
        all
    }

    /// Batched inference without gradients; intermediate buffers come from
    /// and return to `pool`.
    pub fn forward_batch(&self, x: &Tensor<f32>, pool: &mut TensorPool<f32>) -> Tensor<f32> {
        let mut g = Graph::with_pool(std::mem::take(pool));
        let p = g.constants(self.params());
        let xv = g.constant(x);
        let y = self.forward(&mut g, &p, xv);
        let out = g.value(y).clone();
        *pool = g.into_pool();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{seeded_rng, uniform};

    /// The last layer's activations are the output; the hidden ones have
    /// the hidden widths and are non-negative after ReLU.
    #[test]
    fn activations_end_with_the_output_and_follow_the_layer_sizes() {
        let config = MlpConfig {
            sizes: vec![5, 7, 6, 3],
            hidden: Activation::Relu,
            output: Activation::Tanh,
            norm: Default::default(),
        };
        let net = Mlp::<f32>::new(config.clone(), &mut seeded_rng(1)).unwrap();
        let x = uniform::<f32>(1, 5, -2.0, 2.0, &mut seeded_rng(2)).into_vec();
        let acts = net.activations(&x);
        assert_eq!(acts.len(), 7 + 6 + 3);
        assert!(acts[..13].iter().all(|&a| a >= 0.0));
        let mut out = vec![0.0; 3];
        net.forward_into(&x, &mut MlpWorkspace::new(&config), &mut out);
        assert_eq!(&acts[13..], &out[..]);
    }
}
