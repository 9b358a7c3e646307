//! Seeded random initialisation.

use rand::{RngExt, SeedableRng};

use crate::{Scalar, Tensor};

/// The random generator of mes: ChaCha8, whose stream is fixed by its
/// specification, so a seed means the same weights on every machine and
/// every version of `rand`.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator from a 64-bit seed.
pub fn seeded_rng(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// PyTorch's default `nn.Linear` init: Kaiming-uniform with `a = sqrt(5)`,
/// i.e. weights and biases uniform in `+-1/sqrt(fan_in)`. Weights are drawn
/// first, row by row of the `fan_in x fan_out` matrix, then the bias.
pub(crate) fn kaiming_uniform<T: Scalar>(fan_in: usize, fan_out: usize, rng: &mut Rng) -> (Tensor<T>, Tensor<T>) {
    let bound = 1.0 / (fan_in.max(1) as f64).sqrt();
    let mut draw = || T::from_f64(rng.random_range(-bound..bound));
    let weight = Tensor::from_fn(fan_in, fan_out, |_, _| draw());
    let bias = Tensor::from_fn(1, fan_out, |_, _| draw());
    (weight, bias)
}

/// A tensor of uniform values in `[lo, hi)`, for tests and benches.
pub fn uniform<T: Scalar>(rows: usize, cols: usize, lo: f64, hi: f64, rng: &mut Rng) -> Tensor<T> {
    Tensor::from_fn(rows, cols, |_, _| T::from_f64(rng.random_range(lo..hi)))
}
