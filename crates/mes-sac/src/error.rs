//! The one error type of mes-sac.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SacError {
    /// A config value out of its range; `field` is the dotted path (`sac.gamma`).
    #[error("field `{field}` = {value}: {reason}")]
    Config { field: String, value: String, reason: String },
    /// A loss or parameter became NaN or infinite; the run stops.
    #[error("non-finite {what} at epoch {epoch}, update {update}: {value}")]
    NonFinite { what: String, epoch: usize, update: u64, value: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    #[error(transparent)]
    Nn(#[from] mes_nn::NnError),
    /// Another process writes this run directory now.
    #[error(
        "{dir} is being written by {holder} (it holds {dir}/.mes-lock); wait for it to finish or choose another directory"
    )]
    Locked { dir: PathBuf, holder: String },
    /// A directory that holds files mes did not write.
    #[error("{dir}: {message}")]
    Foreign { dir: PathBuf, message: String },
    /// The environment does not fit the agent (spaces, observation width).
    #[error("environment: {0}")]
    Env(String),
}

pub(crate) fn config_error(field: &str, value: impl std::fmt::Display, reason: &str) -> SacError {
    SacError::Config { field: field.into(), value: value.to_string(), reason: reason.into() }
}
