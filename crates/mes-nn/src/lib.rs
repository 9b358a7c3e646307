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

mod adam;
mod augment;
mod behaviour;
mod bf16;
mod error;
mod fork;
mod graph;
mod init;
mod io;
mod kernels;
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
pub use behaviour::{BehaviourNet, GateWorkspace, MultiExpertConfig};
pub use bf16::{Bf16Path, MIN_DIM as BF16_MIN_DIM, Precision, bf16_path, precision, with_precision};
pub use error::NnError;
pub use fork::join;
pub use graph::{Graph, Var};
pub use init::{Rng, seeded_rng, uniform};
pub use io::{
    NamedTensors, Persist, load, load_bytes, load_params_into, save, save_bytes, tensors_from_bytes, tensors_to_bytes,
    write_atomic,
};
pub use linear::Linear;
pub use matmul::{PARALLEL_MIN_FLOPS, set_threads, threads};
pub use mela::{MelaNet, MelaWorkspace};
pub use mlp::{Activation, Mlp, MlpConfig, MlpWorkspace};
pub use module::{Module, Network, polyak_update};
pub use moe::{MoeBlend, MoeNet, MoeWorkspace};
pub use pool::TensorPool;
pub use scalar::Scalar;
pub use tensor::Tensor;
