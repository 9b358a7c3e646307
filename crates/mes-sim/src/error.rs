//! Errors of the simulator crate.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong building or configuring a simulated robot.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot write: {source}")]
    Write { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a valid URDF: {message}")]
    Urdf { path: PathBuf, message: String },
    /// The URDF parsed but is not the robot this env expects.
    #[error("{path}: {message}")]
    Model { path: PathBuf, message: String },
    /// A configuration value outside its range, named by its field path.
    #[error("{file}: `{field}` = {value}: {reason}")]
    Config { file: String, field: String, value: String, reason: String },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error(transparent)]
    Env(#[from] mes_env::EnvError),
    #[error(transparent)]
    Pd(#[from] mes_pd::PdError),
    #[error(transparent)]
    Reward(#[from] mes_reward::RewardError),
}

impl SimError {
    pub(crate) fn config(field: impl Into<String>, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Self::Config { file: "config".into(), field: field.into(), value: value.to_string(), reason: reason.into() }
    }

    /// `Ok` when `v` is finite and in `[lo, hi]`, else a config error naming
    /// `field` and the range: the one range check of every config here.
    pub(crate) fn check_range(field: impl Into<String>, v: f64, lo: f64, hi: f64) -> Result<(), Self> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(Self::config(field, v, format!("must be in [{lo}, {hi}]")))
        }
    }

    /// Names the file a config error came from.
    pub fn in_file(self, file: impl Into<String>) -> Self {
        match self {
            Self::Config { field, value, reason, .. } => Self::Config { file: file.into(), field, value, reason },
            Self::Parse { message, .. } => Self::Parse { file: file.into(), message },
            other => other,
        }
    }
}
