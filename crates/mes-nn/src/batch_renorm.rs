//! A batch renorm's running statistics (see `ops/batch_renorm.rs` for the
//! op and its gradient; its gain and offset are a [`crate::LayerNorm`]'s).

use crate::ops::batch_renorm::{BATCH_RENORM_EPS, Running};
use crate::{Scalar, Tensor};

/// The running mean and variance of one normalised layer (`1 x n` each),
/// starting at 0 and 1 as PyTorch's and sb3-contrib's do. Saved with the
/// network; never trained.
#[derive(Clone, Debug, PartialEq)]
pub struct RunningStats<T = f32> {
    pub mean: Tensor<T>,
    pub var: Tensor<T>,
}

impl<T: Scalar> RunningStats<T> {
    pub fn new(width: usize) -> Self {
        Self { mean: Tensor::zeros(1, width), var: Tensor::full(1, width, T::ONE) }
    }

    pub fn view(&self) -> Running<'_, T> {
        Running { mean: self.mean.data(), var: self.var.data() }
    }

    /// `running += momentum (batch - running)` for mean and variance.
    pub fn absorb(&mut self, mean: &[T], var: &[T], momentum: T) {
        for (r, &b) in self.mean.data_mut().iter_mut().zip(mean) {
            *r = *r + momentum * (b - *r);
        }
        for (r, &b) in self.var.data_mut().iter_mut().zip(var) {
            *r = *r + momentum * (b - *r);
        }
    }

    /// Evaluation mode on one row in place, without allocating.
    pub fn apply_in_place(&self, gain: &[T], offset: &[T], x: &mut [T]) {
        let eps = T::from_f64(BATCH_RENORM_EPS);
        let (mean, var) = (self.mean.data(), self.var.data());
        for (j, v) in x.iter_mut().enumerate() {
            *v = gain[j] * ((*v - mean[j]) / (var[j] + eps).sqrt()) + offset[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::{seeded_rng, uniform};
    use crate::{Activation, Graph, Mlp, MlpConfig, MlpWorkspace, Module, Norm, TensorPool};

    fn net(seed: u64) -> Mlp<f32> {
        let config = MlpConfig {
            sizes: vec![5, 8, 7, 1],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Norm::BatchRenorm,
        };
        Mlp::new(config, &mut seeded_rng(seed)).unwrap()
    }

    /// Running statistics and gains away from their start, so tests see them.
    fn randomise(net: &mut Mlp<f32>, seed: u64) {
        let mut rng = seeded_rng(seed);
        for n in net.norms_mut() {
            n.gain = uniform(1, n.width(), 0.5, 1.5, &mut rng);
            n.offset = uniform(1, n.width(), -0.3, 0.3, &mut rng);
        }
        for r in net.running_stats_mut() {
            let w = r.mean.cols();
            r.mean = uniform(1, w, -0.5, 0.5, &mut rng);
            r.var = uniform(1, w, 0.5, 2.0, &mut rng);
        }
    }

    /// Training mode normalises each layer's input over the batch (mean 0,
    /// unbiased variance ~1, at gain 1 and offset 0), and
    /// absorbing moves the running statistics `momentum` of the way.
    #[test]
    fn training_mode_normalises_over_the_batch_and_feeds_the_running_stats() {
        let mut net = net(1);
        let x: Tensor<f32> = uniform(32, 5, -2.0, 2.0, &mut seeded_rng(2));
        let mut g = Graph::new();
        let p = g.constants(net.params());
        let xv = g.constant(&x);
        let (_, nodes) = net.forward_train(&mut g, &p, xv, false);
        assert_eq!(nodes.len(), 3, "one before each linear map");
        let z = g.value(nodes[1]);
        for c in 0..8 {
            let col: Vec<f32> = (0..32).map(|r| z.get(r, c)).collect();
            let mean = col.iter().sum::<f32>() / 32.0;
            let var = col.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / 31.0;
            assert!(mean.abs() < 1e-5 && (var - 1.0).abs() < 0.05, "column {c}: mean {mean}, var {var}");
        }
        let stats = Mlp::batch_stats(&g, &nodes);
        drop(g);
        let (bm, bv) = stats[1].clone();
        net.absorb_batch_stats(&stats, 0.25);
        let r = &net.running_stats()[1];
        for c in 0..8 {
            assert!((r.mean.get(0, c) - 0.25 * bm[c]).abs() < 1e-6);
            assert!((r.var.get(0, c) - (0.75 + 0.25 * bv[c])).abs() < 1e-6);
        }
    }

    /// The tape's forward is evaluation mode, and the batch-1 forward (no
    /// allocation) is the tape's.
    #[test]
    fn evaluation_mode_uses_the_running_stats_on_the_tape_and_in_place() {
        let mut net = net(3);
        randomise(&mut net, 4);
        let x: Tensor<f32> = uniform(6, 5, -2.0, 2.0, &mut seeded_rng(5));
        let batch = net.forward_batch(&x, &mut TensorPool::new());
        let mut ws = MlpWorkspace::new(net.config());
        for r in 0..6 {
            let mut out = [0.0f32];
            net.forward_into(x.row(r), &mut ws, &mut out);
            assert!((out[0] - batch.get(r, 0)).abs() < 1e-5, "row {r}: {out:?} vs {}", batch.get(r, 0));
            // One row alone gives the same value (to the products' rounding):
            // no batch statistics in it.
            let one = net.forward_batch(&Tensor::from_vec(1, 5, x.row(r).to_vec()).unwrap(), &mut TensorPool::new());
            assert!((one.get(0, 0) - batch.get(r, 0)).abs() < 1e-5);
        }
    }

    /// Evaluation mode through the whole net against finite differences.
    #[test]
    fn a_batch_renormed_mlp_passes_the_gradient_check() {
        let mut net = net(6);
        randomise(&mut net, 7);
        let net = net.cast::<f64>();
        let x: Tensor<f64> = uniform(4, 5, -1.0, 1.0, &mut seeded_rng(8));
        crate::ops::gradcheck::check_network(&net, &x);
    }

    /// The running statistics are saved beside the parameters (as buffers,
    /// which no optimiser sees) and come back.
    #[test]
    fn running_stats_survive_a_file_and_are_not_parameters() {
        let mut net = net(9);
        randomise(&mut net, 10);
        assert_eq!(net.params().len(), 6 + 6, "a gain and an offset before each of the 3 maps");
        assert_eq!(net.buffer_names().len(), 6);
        assert_eq!(net.buffer_names()[..2], ["norms.0.running_mean", "norms.0.running_var"]);
        let bytes = crate::save_bytes(&net, &[]).unwrap();
        let back: Mlp<f32> = crate::load_bytes(&bytes, std::path::Path::new("q.safetensors")).unwrap();
        assert_eq!(back, net);
        let mut into = self::net(11);
        crate::load_params_into(&mut into, &bytes, std::path::Path::new("q.safetensors")).unwrap();
        assert_eq!(into, net);
    }
}
