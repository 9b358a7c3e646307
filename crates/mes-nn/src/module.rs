//! What every network offers: its parameters in a fixed order, and a
//! forward pass on the tape.

use crate::graph::{Graph, Var};
use crate::{Scalar, Tensor};

/// Something with parameters in a fixed order.
///
/// Invariant: `params`, `params_mut` and `param_names` list the same
/// tensors in the same order; [`Network::forward`] takes their vars in it.
pub trait Module<T: Scalar> {
    fn params(&self) -> Vec<&Tensor<T>>;
    fn params_mut(&mut self) -> Vec<&mut Tensor<T>>;
    /// File names of the parameters, e.g. `expert.0.layers.1.weight`.
    fn param_names(&self) -> Vec<String>;

    /// State that is saved with the parameters but never trained (a batch
    /// renorm's running statistics), with its file names; none by default.
    fn buffers(&self) -> Vec<&Tensor<T>> {
        Vec::new()
    }
    fn buffer_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// The parameters, then the buffers: what a file holds, in its order.
    fn state_mut(&mut self) -> Vec<&mut Tensor<T>> {
        self.params_mut()
    }

    /// Total number of scalars.
    fn num_params(&self) -> usize {
        self.params().iter().map(|p| p.len()).sum()
    }
}

/// A differentiable map from observation rows (`B x input_dim`) to outputs
/// (`B x output_dim`): what SAC's actor and critics are generic over.
pub trait Network<T: Scalar>: Module<T> {
    /// Width of the observation rows it reads (it may read only some columns).
    fn input_dim(&self) -> usize;
    fn output_dim(&self) -> usize;
    /// The forward pass on the tape; `params` are this network's parameters
    /// as vars, from [`Graph::params`] (trained) or [`Graph::constants`] (frozen).
    fn forward(&self, g: &mut Graph<'_, T>, params: &[Var], x: Var) -> Var;
}

/// Polyak averaging of a target network: `target <- (1 - tau) target + tau source`.
///
/// # Panics
/// If the two networks' parameters differ in number or shape.
pub fn polyak_update<T: Scalar, M: Module<T>>(target: &mut M, source: &M, tau: T) {
    let src = source.params();
    let mut dst = target.params_mut();
    assert_eq!(src.len(), dst.len(), "polyak_update: parameter lists differ");
    for (d, s) in dst.iter().zip(&src) {
        assert_eq!(d.shape(), s.shape(), "polyak_update: shapes differ");
    }
    let keep = T::ONE - tau;
    let blend = |d: &mut [T], s: &[T]| {
        for (di, &si) in d.iter_mut().zip(s) {
            *di = keep * *di + tau * si;
        }
    };
    let lens = src.iter().map(|s| s.len());
    if crate::threads() > 1 && lens.clone().sum::<usize>() >= POLYAK_SPLIT_MIN_LEN {
        // Element-wise, so any cut gives the same bits: the first half of
        // all elements on this lane, the rest on the other, in one fork.
        let (k, at) = crate::fork::half_of(lens);
        let ((d0, d1), (s0, s1)) = (dst.split_at_mut(k), src.split_at(k));
        let (dk, d1) = crate::fork::split_first(d1);
        let ((dk, dk1), (sk, sk1)) = (dk.data_mut().split_at_mut(at), s1[0].data().split_at(at));
        crate::join(
            || {
                d0.iter_mut().zip(s0).for_each(|(d, s)| blend(d.data_mut(), s.data()));
                blend(dk, sk);
            },
            || {
                blend(dk1, sk1);
                d1.iter_mut().zip(&s1[1..]).for_each(|(d, s)| blend(d.data_mut(), s.data()));
            },
        );
    } else {
        dst.iter_mut().zip(&src).for_each(|(d, s)| blend(d.data_mut(), s.data()));
    }
}

/// Networks with at least this many parameters are blended on two lanes.
const POLYAK_SPLIT_MIN_LEN: usize = 8192;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Mlp, MlpConfig, seeded_rng};

    #[test]
    fn polyak_moves_target_by_tau() {
        let cfg = MlpConfig::paper(3, 2);
        let source = Mlp::<f64>::new(cfg.clone(), &mut seeded_rng(1)).unwrap();
        let mut target = Mlp::<f64>::new(cfg, &mut seeded_rng(2)).unwrap();
        let before = target.clone();
        polyak_update(&mut target, &source, 0.005);
        for ((t, b), s) in target.params().iter().zip(before.params()).zip(source.params()) {
            for ((&t, &b), &s) in t.data().iter().zip(b.data()).zip(s.data()) {
                assert!((t - (0.995 * b + 0.005 * s)).abs() < 1e-15);
            }
        }
    }
}
