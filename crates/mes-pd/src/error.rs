//! The one error type of mes-pd.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PdError {
    #[error("{file}: {source}")]
    Io { file: PathBuf, source: std::io::Error },
    /// Not TOML, or not a PD config (an unknown or missing field, a wrong type).
    #[error("{file}: {source}")]
    Parse { file: PathBuf, source: Box<toml::de::Error> },
    /// An invalid value found in a config file.
    #[error("{file}: {source}")]
    InFile { file: PathBuf, source: Box<PdError> },
    /// A value out of its range; `field` is its path, e.g. `joints[3].gains.kp`.
    #[error("`{field}` = {value}: {reason}")]
    Invalid { field: String, value: String, reason: &'static str },
    /// Slices or configs whose lengths do not fit together.
    #[error("{what}: expected {expected} entries, got {found}")]
    Length { what: &'static str, expected: usize, found: usize },
    /// A policy action that is NaN or infinite; the previous action is kept.
    #[error("action for joint {joint} is {value}")]
    NonFiniteAction { joint: usize, value: f64 },
}

impl PdError {
    pub(crate) fn invalid(field: impl Into<String>, value: impl ToString, reason: &'static str) -> Self {
        Self::Invalid { field: field.into(), value: value.to_string(), reason }
    }
}
