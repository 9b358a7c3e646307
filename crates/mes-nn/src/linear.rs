//! A fully connected layer `y = x W + b`.

use crate::graph::{Graph, Var};
use crate::init::{Rng, kaiming_uniform};
use crate::{Scalar, Tensor};

/// `y = x W + b` with `W` stored `in x out` (so `x W` reads `W` row by row,
/// the order the batch-1 kernel streams it) and `b` of `1 x out`.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear<T = f32> {
    pub weight: Tensor<T>,
    pub bias: Tensor<T>,
}

impl<T: Scalar> Linear<T> {
    /// PyTorch-like seeded init (see [`crate::seeded_rng`]).
    pub fn new(fan_in: usize, fan_out: usize, rng: &mut Rng) -> Self {
        let (weight, bias) = kaiming_uniform(fan_in, fan_out, rng);
        Self { weight, bias }
    }

    /// All-zero layer (the shape a file is loaded into).
    pub fn zeros(fan_in: usize, fan_out: usize) -> Self {
        Self { weight: Tensor::zeros(fan_in, fan_out), bias: Tensor::zeros(1, fan_out) }
    }

    pub fn fan_in(&self) -> usize {
        self.weight.rows()
    }

    pub fn fan_out(&self) -> usize {
        self.weight.cols()
    }

    /// `x W + b` on the tape, with `weight` and `bias` the vars of this layer's params.
    pub fn forward(g: &mut Graph<'_, T>, weight: Var, bias: Var, x: Var) -> Var {
        g.linear(x, weight, bias)
    }
}
