//! The crate's one error type.

/// Everything that can go wrong building or configuring an env.
///
/// Messages name the offending field or variable and its value, so a bad
/// config file can be fixed from the message alone.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// A box space is malformed (bounds of different lengths, NaN, `low > high`)
    /// or indexed out of range.
    #[error("invalid box space: {0}")]
    Space(String),

    /// A layout is malformed: empty name or zero width.
    #[error("invalid observation layout: {0}")]
    Layout(String),

    /// A state variable name that the layout does not know.
    #[error("unknown state variable `{name}`; known variables: {}", .known.join(", "))]
    UnknownVar {
        /// The name asked for.
        name: String,
        /// The layout's names, in order.
        known: Vec<String>,
    },

    /// A state variable named twice, in a layout or a selection.
    #[error("state variable `{name}` appears twice")]
    DuplicateVar {
        /// The repeated name.
        name: String,
    },

    /// A selection of state variables that names none.
    #[error("empty selection of state variables")]
    EmptySelection,

    /// An env's layout does not cover its observation vector exactly.
    #[error("layout has {layout_dim} columns but the observation space has {obs_dim}")]
    LayoutMismatch {
        /// Columns the layout names.
        layout_dim: usize,
        /// Dimensions of the observation space.
        obs_dim: usize,
    },

    /// A configuration value out of its allowed range.
    #[error("invalid `{field}` = {value}: {reason}")]
    Config {
        /// The parameter's name, as in the config file.
        field: &'static str,
        /// The rejected value, printed.
        value: String,
        /// What the value must satisfy.
        reason: &'static str,
    },

    /// `check_env` found a broken invariant.
    #[error("env check failed: {0}")]
    Check(String),
}
