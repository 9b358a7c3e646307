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
        let old = &self.config().sizes;
        let err = |reason: String| NnError::Config { field: "sizes".into(), value: format!("{:?}", spec.sizes), reason };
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
