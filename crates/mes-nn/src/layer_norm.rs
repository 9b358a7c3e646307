//! A layer norm's parameters: a gain and an offset per unit (see
//! `ops/norm.rs` for the op and its gradient); a batch renorm's gain and
//! offset are the same pair.

use serde::{Deserialize, Serialize};

use crate::graph::{Graph, Var};
use crate::ops::norm::layer_norm_row;
use crate::{Scalar, Tensor};

/// Normalisation between a hidden layer's linear map and its activation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Norm {
    /// None: the paper's networks.
    #[default]
    None,
    /// [`LayerNorm`] after every hidden layer (RLPD, DroQ), beyond the paper.
    Layer,
    /// Batch renormalisation before every linear map, of the input and of
    /// each hidden activation (CrossQ's critics, as sb3-contrib places it),
    /// beyond the paper: the gain and offset are a [`LayerNorm`]'s, the
    /// running statistics a [`crate::RunningStats`]. The tape's forward is
    /// evaluation mode; [`crate::Mlp::forward_train`] is training mode.
    BatchRenorm,
}

impl Norm {
    pub fn is_none(&self) -> bool {
        *self == Norm::None
    }
}

/// `y = gain * normalise(x) + offset` over each row, `gain` starting at 1
/// and `offset` at 0 (PyTorch's `LayerNorm` init).
#[derive(Clone, Debug, PartialEq)]
pub struct LayerNorm<T = f32> {
    pub gain: Tensor<T>,
    pub offset: Tensor<T>,
}

impl<T: Scalar> LayerNorm<T> {
    pub fn new(width: usize) -> Self {
        Self { gain: Tensor::full(1, width, T::ONE), offset: Tensor::zeros(1, width) }
    }

    pub fn width(&self) -> usize {
        self.gain.cols()
    }

    /// On the tape, with `gain` and `offset` the vars of this norm's params.
    pub fn forward(g: &mut Graph<'_, T>, gain: Var, offset: Var, x: Var) -> Var {
        g.layer_norm(x, gain, offset)
    }

    /// One row in place, without allocating (the batch-1 forward).
    pub fn apply_in_place(&self, x: &mut [T], scratch: &mut [T]) {
        let scratch = &mut scratch[..x.len()];
        layer_norm_row(x, self.gain.data(), self.offset.data(), scratch);
        x.copy_from_slice(scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::{seeded_rng, uniform};
    use crate::{Activation, Mlp, MlpConfig, MlpWorkspace, Module, Network, TensorPool};

    fn config(norm: Norm) -> MlpConfig {
        MlpConfig { sizes: vec![5, 8, 7, 2], hidden: Activation::Relu, output: Activation::Identity, norm }
    }

    /// Each hidden layer's output, before its ReLU, has mean 0 and
    /// variance 1 over its units at the initial gain and offset.
    #[test]
    fn hidden_rows_are_normalised_before_the_activation() {
        let x = [0.3f32, -1.2, 2.0, 0.7, -0.1];
        let net = Mlp::<f32>::new(config(Norm::Layer), &mut seeded_rng(1)).unwrap();
        let layer = &net.layers()[0];
        let mut z = layer.bias.data().to_vec();
        crate::kernels::gemv_acc(&mut z, &x, layer.weight.data(), 1.0);
        net.norms()[0].apply_in_place(&mut z, &mut [0.0; 8]);
        let mean = z.iter().sum::<f32>() / 8.0;
        let var = z.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / 8.0;
        assert!(mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-3, "mean {mean}, var {var}");
    }

    /// The norms draw nothing from the generator, so the normed net's
    /// linear layers are the plain net's; its gains and offsets are
    /// parameters of their own, named and counted.
    #[test]
    fn norms_add_parameters_and_leave_the_layers_alone() {
        let plain = Mlp::<f32>::new(config(Norm::None), &mut seeded_rng(2)).unwrap();
        let normed = Mlp::<f32>::new(config(Norm::Layer), &mut seeded_rng(2)).unwrap();
        assert_eq!(plain.layers(), normed.layers());
        assert_eq!(normed.num_params(), plain.num_params() + 2 * (8 + 7));
        let names = normed.param_names();
        assert_eq!(names.len(), normed.params().len());
        assert_eq!(&names[6..], ["norms.0.weight", "norms.0.bias", "norms.1.weight", "norms.1.bias"]);
    }

    /// Gains and offsets away from their initial 1 and 0, so a test sees them.
    fn randomise_norms<T: Scalar>(net: &mut Mlp<T>, rng: &mut crate::Rng) {
        for n in net.norms_mut() {
            n.gain = uniform(1, n.width(), 0.5, 1.5, rng);
            n.offset = uniform(1, n.width(), -0.3, 0.3, rng);
        }
    }

    /// The batch-1 forward (no allocation) is the tape's forward.
    #[test]
    fn forward_into_matches_the_tape() {
        let mut net = Mlp::<f32>::new(config(Norm::Layer), &mut seeded_rng(3)).unwrap();
        let mut rng = seeded_rng(4);
        randomise_norms(&mut net, &mut rng);
        let x: Tensor<f32> = uniform(6, 5, -2.0, 2.0, &mut rng);
        let batch = net.forward_batch(&x, &mut TensorPool::new());
        let mut ws = MlpWorkspace::new(net.config());
        for r in 0..6 {
            let mut out = [0.0f32; 2];
            net.forward_into(x.row(r), &mut ws, &mut out);
            for c in 0..2 {
                assert!((out[c] - batch.row(r)[c]).abs() < 1e-5, "row {r}: {out:?} vs {:?}", batch.row(r));
            }
        }
        let acts = net.activations(x.row(0));
        assert!(acts[15..].iter().zip(batch.row(0)).all(|(a, b)| (a - b).abs() < 1e-5), "{acts:?}");
    }

    /// A normed MLP against finite differences, every parameter (gains
    /// and offsets included), through the ReLUs.
    #[test]
    fn a_normed_mlp_passes_the_gradient_check() {
        let mut net = Mlp::<f64>::new(config(Norm::Layer), &mut seeded_rng(5)).unwrap();
        let mut rng = seeded_rng(6);
        randomise_norms(&mut net, &mut rng);
        let x: Tensor<f64> = uniform(4, 5, -1.0, 1.0, &mut rng);
        crate::ops::gradcheck::check_network(&net, &x);
        assert_eq!(net.output_dim(), 2);
    }

    /// Saved and loaded, a normed net is the same net; a plain net's file
    /// says nothing of norms (its bytes are what they were before norms).
    #[test]
    fn a_normed_mlp_survives_a_file() {
        let mut net = Mlp::<f32>::new(config(Norm::Layer), &mut seeded_rng(7)).unwrap();
        net.norms_mut()[1].gain = uniform(1, 7, 0.5, 1.5, &mut seeded_rng(8));
        let bytes = crate::save_bytes(&net, &[]).unwrap();
        let back: Mlp<f32> = crate::load_bytes(&bytes, std::path::Path::new("net.safetensors")).unwrap();
        assert_eq!(back, net);
        let plain = Mlp::<f32>::new(config(Norm::None), &mut seeded_rng(7)).unwrap();
        let text = String::from_utf8_lossy(&crate::save_bytes(&plain, &[]).unwrap()).into_owned();
        assert!(!text.contains("norm"), "a plain MLP's file names norms");
    }

    /// Eq. 16 cannot grow a normed network (zero units would change its
    /// norms' statistics): refused by name, not grown wrong.
    #[test]
    fn augmenting_a_normed_net_is_refused() {
        let net = Mlp::<f32>::new(config(Norm::Layer), &mut seeded_rng(9)).unwrap();
        let spec = crate::AugmentSpec {
            sizes: vec![5, 16, 16, 2],
            old_inputs: (0..5).collect(),
            new_inputs: (0..5).collect(),
        };
        let err = net.augment(&spec).unwrap_err().to_string();
        assert!(err.contains("norm"), "{err}");
    }
}
