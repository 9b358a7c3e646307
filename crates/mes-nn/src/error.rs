//! The one error type of mes-nn.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// Tensors or network configs whose shapes do not fit together.
    #[error("shape error: {0}")]
    Shape(String),
    /// A network config that cannot describe a network.
    #[error("invalid network config: field `{field}` = {value}: {reason}")]
    Config { field: String, value: String, reason: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// A file that is not valid safetensors (truncated, corrupt header, ...).
    #[error("{path}: not a valid safetensors file: {message}")]
    Format { path: PathBuf, message: String },
    /// A safetensors file whose metadata does not describe this kind of network.
    #[error("{path}: bad metadata: {message}")]
    Metadata { path: PathBuf, message: String },
    #[error("{path}: tensor `{name}` is missing")]
    MissingTensor { path: PathBuf, name: String },
    #[error("{path}: tensor `{name}` has shape {found:?}, expected {expected:?}")]
    TensorShape { path: PathBuf, name: String, expected: Vec<usize>, found: Vec<usize> },
    #[error("{path}: tensor `{name}` has dtype {found}, expected {expected}")]
    TensorDtype { path: PathBuf, name: String, expected: String, found: String },
    #[error("non-finite value in `{name}`")]
    NonFinite { name: String },
}
