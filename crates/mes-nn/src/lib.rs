//! mes-nn: the neural networks of Multi-Expert Synthesis.
//!
//! - [`Tensor`]: a 2-D row-major tensor (rows = batch) whose products run on faer.
//! - [`Graph`]: a tape for reverse-mode autodiff; every op has a
//!   finite-difference gradient check in f64 (the code is generic over [`Scalar`]).
//! - [`Mlp`], [`Adam`], [`polyak_update`]: the building blocks of SAC.
//! - [`MelaNet`] (eq. 15, gate outputs blend expert *parameters*) and
//!   [`MoeNet`] (eq. 17, gate outputs blend expert *actions*), each with a
//!   [`BehaviourNet`] gate; [`Mlp::augment`] grows an expert (eq. 16).
//! - `forward_into`: batch-1 inference without allocation, for the 25 Hz loop.
//! - [`save`] / [`load`]: safetensors files with the network config in the metadata.
//!
//! An MLP's forward pass on the tape, the backward pass, and one Adam step
//! down the gradient; batch-1 inference gives the tape's numbers:
//!
//! ```
//! use mes_nn::{Activation, Adam, AdamConfig, Graph, Mlp, MlpConfig, MlpWorkspace};
//! use mes_nn::{Module, Network, Tensor, seeded_rng};
//!
//! let config = MlpConfig { sizes: vec![3, 16, 2], hidden: Activation::Relu, output: Activation::Identity, norm: Default::default() };
//! let mut net = Mlp::<f32>::new(config.clone(), &mut seeded_rng(0))?;
//! let x = Tensor::from_vec(2, 3, vec![0.5, -1.0, 2.0, 0.0, 1.0, -0.5])?;
//! // loss = mean(y^2) over the batch; returns it, y and d loss / d parameters.
//! let pass = |net: &Mlp| {
//!     let mut g = Graph::new();
//!     let params = g.params(net.params());
//!     let input = g.input(x.clone());
//!     let y = net.forward(&mut g, &params, input);
//!     let y2 = g.square(y);
//!     let loss = g.mean(y2);
//!     g.backward(loss)?;
//!     Ok::<_, mes_nn::NnError>((g.value(loss).item(), g.value(y).clone(), g.take_grads(&params)))
//! };
//! let (before, y, grads) = pass(&net)?;
//! let mut out = [0.0f32; 2];
//! net.forward_into(x.row(1), &mut MlpWorkspace::new(&config), &mut out);
//! assert!((out[0] - y.get(1, 0)).abs() < 1e-5 && (out[1] - y.get(1, 1)).abs() < 1e-5);
//! let mut adam = Adam::new(AdamConfig { lr: 1e-2, ..AdamConfig::default() }, &net.params())?;
//! adam.step(net.params_mut(), &grads)?;
//! assert!(pass(&net)?.0 < before);
//! # Ok::<(), mes_nn::NnError>(())
//! ```

mod adam;
mod augment;
mod batch_renorm;
mod behaviour;
mod bf16;
mod error;
mod fastmath;
mod fork;
mod graph;
mod init;
mod io;
mod kernels;
mod layer_norm;
mod linear;
mod matmul;
mod mela;
mod mlp;
mod module;
mod moe;
mod ops;
mod pool;
mod scalar;
mod tensor;

pub use adam::{Adam, AdamConfig, AdamState};
pub use augment::AugmentSpec;
pub use batch_renorm::RunningStats;
pub use behaviour::{BehaviourNet, GateWorkspace, MultiExpertConfig};
pub use bf16::{BF16_PATH_VAR, Bf16Path, MIN_DIM as BF16_MIN_DIM, Precision, bf16_path, precision, with_precision};
pub use error::NnError;
pub use fork::join;
pub use graph::{Graph, Var};
pub use init::{Rng, seeded_rng, uniform};
pub use io::{
    NamedTensors, Persist, load, load_bytes, load_params_into, save, save_bytes, tensors_from_bytes, tensors_to_bytes,
    write_atomic,
};
pub use layer_norm::{LayerNorm, Norm};
pub use linear::Linear;
pub use matmul::{PARALLEL_MIN_FLOPS, set_threads, threads};
pub use mela::{MelaNet, MelaWorkspace};
pub use mlp::{Activation, Mlp, MlpConfig, MlpWorkspace};
pub use module::{Module, Network, polyak_update};
pub use moe::{MoeBlend, MoeNet, MoeWorkspace};
pub use ops::batch_renorm::{BATCH_RENORM_EPS, Running};
pub use ops::norm::LAYER_NORM_EPS;
pub use pool::TensorPool;
pub use scalar::Scalar;
pub use tensor::Tensor;
