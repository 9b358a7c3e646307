//! The crate's error: a message naming file, field and value, optionally
//! wrapped in the context it happened in ("stage 2, gate warm start: ...").

use std::fmt::Display;

use mes_env::EnvError;
use mes_nn::NnError;
use mes_sac::SacError;
use mes_sim::SimError;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A bad config, file or combination, said in words.
    #[error("{0}")]
    Message(String),
    /// `context: the error underneath`.
    #[error("{context}: {source}")]
    Context {
        context: String,
        #[source]
        source: Box<PipelineError>,
    },
    #[error(transparent)]
    Sac(#[from] SacError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Nn(#[from] NnError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

/// `return Err(PipelineError::Message(format!(...)))`.
macro_rules! bail {
    ($($t:tt)*) => {
        return Err($crate::error::PipelineError::Message(format!($($t)*)))
    };
}

/// `PipelineError::Message(format!(...))`.
macro_rules! err {
    ($($t:tt)*) => {
        $crate::error::PipelineError::Message(format!($($t)*))
    };
}

pub(crate) use {bail, err};

/// Adds what was being done to an error (or a missing value).
pub trait Context<T> {
    fn context<C: Display>(self, context: C) -> Result<T>;
    fn with_context<C: Display, F: FnOnce() -> C>(self, f: F) -> Result<T>;
}

impl<T, E: Into<PipelineError>> Context<T> for std::result::Result<T, E> {
    fn context<C: Display>(self, context: C) -> Result<T> {
        self.map_err(|e| PipelineError::Context { context: context.to_string(), source: Box::new(e.into()) })
    }

    fn with_context<C: Display, F: FnOnce() -> C>(self, f: F) -> Result<T> {
        self.map_err(|e| PipelineError::Context { context: f().to_string(), source: Box::new(e.into()) })
    }
}

impl<T> Context<T> for Option<T> {
    fn context<C: Display>(self, context: C) -> Result<T> {
        self.ok_or_else(|| PipelineError::Message(context.to_string()))
    }

    fn with_context<C: Display, F: FnOnce() -> C>(self, f: F) -> Result<T> {
        self.ok_or_else(|| PipelineError::Message(f().to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contexts_chain_into_one_message() {
        let e: Result<()> = Err(err!("field `x` = 3: must be below 2"));
        let e = e.context("configs/a.toml").context("stage 2").unwrap_err();
        assert_eq!(e.to_string(), "stage 2: configs/a.toml: field `x` = 3: must be below 2");
        let none: Option<u8> = None;
        assert_eq!(none.context("no such expert").unwrap_err().to_string(), "no such expert");
    }
}
