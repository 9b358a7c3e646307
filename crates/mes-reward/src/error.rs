//! The one error type of mes-reward.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RewardError {
    #[error("{file}: {source}")]
    Io { file: PathBuf, source: std::io::Error },
    /// Not TOML, or not a reward spec (an unknown or missing field, a wrong type).
    #[error("{file}: {source}")]
    Parse { file: PathBuf, source: Box<toml::de::Error> },
    /// A spec that parses but cannot describe a reward.
    #[error("{file}: term `{term}`: `{field}` = {value}: {reason}")]
    Invalid { file: PathBuf, term: String, field: &'static str, value: String, reason: &'static str },
    /// An evaluation given a different number of inputs than the reward has terms.
    #[error("{what}: expected {expected} entries, got {found}")]
    InputCount { what: &'static str, expected: usize, found: usize },
    /// A residual input for an indicator term, or the other way round.
    #[error("term `{term}`: expected a {expected} input")]
    InputKind { term: String, expected: &'static str },
    /// Desired and current values of different lengths.
    #[error("term `{term}`: desired value has {desired} components, current value has {current}")]
    ResidualLength { term: String, desired: usize, current: usize },
    /// Imitation inputs given to a reward without imitation part, or missing for one with it.
    #[error("reward `{reward}`: {reason}")]
    Imitation { reward: String, reason: &'static str },
}
