//! Network augmentation (eq. 16, Figure 5): grow an expert to the layer
//! sizes and input set of the largest one, so MELA can blend parameters.
//!
//! Every new connection is zero, so the grown network computes the same
//! function and new inputs have no effect until training moves them. New
//! neurons stay silent in the expert alone (their weights get no gradient
//! there), but inside MELA they are blended with other experts' live
//! neurons, so they receive `alpha_i` times the blended gradient and learn.

use crate::{Linear, Mlp, MlpConfig, NnError, Scalar, Tensor};

/// How to grow an [`Mlp`]: its new layer sizes, and where each of its
/// current input columns goes in the new input list.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AugmentSpec {
    /// New `[in, hidden.., out]`; every size at least the old one, same depth and output width.
    pub sizes: Vec<usize>,
    /// Observation columns the network reads now, in input order.
    pub old_inputs: Vec<usize>,
    /// Observation columns it will read: a superset of `old_inputs`, any order.
    pub new_inputs: Vec<usize>,
}

impl<T: Scalar> Mlp<T> {
    /// A copy grown to `spec` with all new connections zero (eq. 16).
    pub fn augment(&self, spec: &AugmentSpec) -> Result<Mlp<T>, NnError> {
        if !self.config().norm.is_none() {
            // Zero units would enter a LayerNorm's mean and variance, so the
            // grown network would no longer compute the expert's function.
            return Err(NnError::Config {
                field: "norm".into(),
                value: format!("{:?}", self.config().norm),
                reason: "a normed network cannot be grown by eq. 16: new zero units shift its norms' statistics".into(),
            });
        }
        let old = &self.config().sizes;
        let err =
            |reason: String| NnError::Config { field: "sizes".into(), value: format!("{:?}", spec.sizes), reason };
        if spec.sizes.len() != old.len() {
            return Err(err(format!("depth must stay {} (old sizes {old:?})", old.len())));
        }
        if spec.sizes.last() != old.last() {
            return Err(err(format!("output width must stay {:?}", old.last())));
        }
        if let Some(l) = spec.sizes.iter().zip(old).position(|(n, o)| n < o) {
            return Err(err(format!("layer {l} would shrink from {} to {}", old[l], spec.sizes[l])));
        }
        if spec.old_inputs.len() != old[0] {
            return Err(NnError::Config {
                field: "old_inputs".into(),
                value: format!("{} columns", spec.old_inputs.len()),
                reason: format!("the network reads {} inputs", old[0]),
            });
        }
        if spec.new_inputs.len() != spec.sizes[0] {
            return Err(NnError::Config {
                field: "new_inputs".into(),
                value: format!("{} columns", spec.new_inputs.len()),
                reason: format!("the new input layer is {} wide", spec.sizes[0]),
            });
        }
        // Row of the new first layer that each old input row moves to.
        let mut row_of = Vec::with_capacity(old[0]);
        for &c in &spec.old_inputs {
            let Some(pos) = spec.new_inputs.iter().position(|&n| n == c) else {
                return Err(NnError::Config {
                    field: "new_inputs".into(),
                    value: format!("{:?}", spec.new_inputs),
                    reason: format!("must contain every old input; column {c} is missing"),
                });
            };
            row_of.push(pos);
        }
        let layers = self
            .layers()
            .iter()
            .enumerate()
            .map(|(l, layer)| {
                let (rows, cols) = (spec.sizes[l], spec.sizes[l + 1]);
                let mut weight = Tensor::zeros(rows, cols);
                // Only the first layer's rows move; deeper ones keep their index.
                for r in 0..layer.fan_in() {
                    let dst = if l == 0 { row_of[r] } else { r };
                    weight.row_mut(dst)[..layer.fan_out()].copy_from_slice(layer.weight.row(r));
                }
                let mut bias = Tensor::zeros(1, cols);
                bias.data_mut()[..layer.fan_out()].copy_from_slice(layer.bias.data());
                Linear { weight, bias }
            })
            .collect();
        let config = MlpConfig { sizes: spec.sizes.clone(), ..self.config().clone() };
        Mlp::from_layers(config, layers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::{seeded_rng, uniform};
    use crate::{Activation, Module};

    fn expert() -> Mlp<f32> {
        let config = MlpConfig {
            sizes: vec![4, 16, 16, 3],
            hidden: Activation::Relu,
            output: Activation::Tanh,
            norm: Default::default(),
        };
        Mlp::new(config, &mut seeded_rng(1)).unwrap()
    }

    fn spec() -> AugmentSpec {
        AugmentSpec { sizes: vec![6, 32, 24, 3], old_inputs: vec![0, 1, 2, 3], new_inputs: vec![5, 0, 1, 9, 2, 3] }
    }

    fn gather(x: &Tensor<f32>, cols: &[usize]) -> Tensor<f32> {
        Tensor::from_fn(x.rows(), cols.len(), |r, c| x.get(r, cols[c]))
    }

    #[test]
    fn grown_network_computes_the_same_function() {
        let (old, spec) = (expert(), spec());
        let grown = old.augment(&spec).unwrap();
        assert_eq!(grown.config().sizes, spec.sizes);
        let x: Tensor<f32> = uniform(32, 10, -3.0, 3.0, &mut seeded_rng(2));
        let before = old.forward_batch(&gather(&x, &spec.old_inputs), &mut crate::TensorPool::new());
        let after = grown.forward_batch(&gather(&x, &spec.new_inputs), &mut crate::TensorPool::new());
        assert!(before.max_abs_diff(&after) <= 1e-6, "outputs moved by {}", before.max_abs_diff(&after));
        assert!(grown.num_params() > old.num_params());
    }

    #[test]
    fn new_inputs_have_no_effect_before_training() {
        let grown = expert().augment(&spec()).unwrap();
        let mut x: Tensor<f32> = uniform(16, 6, -1.0, 1.0, &mut seeded_rng(3));
        let before = grown.forward_batch(&x, &mut crate::TensorPool::new());
        // Columns 0 and 3 of the new input list are the new observations 5 and 9.
        for r in 0..16 {
            x.set(r, 0, 100.0 * (r as f32 + 1.0));
            x.set(r, 3, -50.0);
        }
        assert_eq!(before, grown.forward_batch(&x, &mut crate::TensorPool::new()));
    }

    #[test]
    fn shrinking_or_dropping_inputs_is_an_error() {
        let old = expert();
        let shrink = AugmentSpec { sizes: vec![6, 8, 24, 3], ..spec() };
        assert!(old.augment(&shrink).unwrap_err().to_string().contains("layer 1 would shrink"));
        let dropped = AugmentSpec { new_inputs: vec![5, 0, 1, 9, 2, 7], ..spec() };
        assert!(old.augment(&dropped).unwrap_err().to_string().contains("column 3 is missing"));
        let output = AugmentSpec { sizes: vec![6, 32, 24, 4], ..spec() };
        assert!(old.augment(&output).is_err());
    }
}
