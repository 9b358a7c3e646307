//! The one error type of state selection.

use std::path::PathBuf;

/// What can go wrong in state selection; every variant names the offending
/// field, state, variable or file.
#[derive(Debug, thiserror::Error)]
pub enum StateSelError {
    /// A config field out of its range.
    #[error("field `{field}` = {value}: {reason}")]
    Config { field: &'static str, value: String, reason: &'static str },
    /// Fewer measured states than the config's `N`.
    #[error("{given} measured states given, `statesel.measured_states` (N) asks for {needed}")]
    TooFewStates { given: usize, needed: usize },
    /// A measured state whose width is not the layout's.
    #[error("measured state {index} has {width} columns, the layout has {expected}")]
    StateWidth { index: usize, width: usize, expected: usize },
    /// A measured state with a NaN or infinite entry.
    #[error("measured state {index} has a non-finite value in column {column}")]
    NonFiniteState { index: usize, column: usize },
    /// The value function returned NaN or an infinity.
    #[error("the value function returned {value} at measured state {index}")]
    NonFiniteValue { index: usize, value: f64 },
    /// A perturbation range for a variable the layout does not have.
    #[error("`statesel.ranges` names unknown state variable `{name}`; known: {}", known.join(", "))]
    UnknownRangeVar { name: String, known: Vec<String> },
    /// A network that cannot serve as a value function.
    #[error("value network: {0}")]
    ValueNet(String),
    /// The trainer's layout does not list the variables it was asked to use.
    #[error("iteration {iteration}: trained on {found:?}, asked for {expected:?}")]
    LayoutMismatch { iteration: usize, expected: Vec<String>, found: Vec<String> },
    /// Algorithm 2 found no required variable: there is nothing left to train on.
    #[error(
        "iteration {iteration}: no state variable is required (lower `statesel.delta_relevant` or `delta_required`)"
    )]
    NothingRequired { iteration: usize },
    /// The caller's trainer failed.
    #[error("iteration {iteration}: training failed: {source}")]
    Trainer { iteration: usize, source: Box<dyn std::error::Error + Send + Sync> },
    /// Writing an output file failed.
    #[error("writing {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// Serialising the report failed.
    #[error("serialising the relevance report: {0}")]
    Json(#[from] serde_json::Error),
    /// Drawing the bar plot failed.
    #[error("drawing {}: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}
