//! mes-statesel: automatic state-space selection (section 4.2 of the MES
//! paper).
//!
//! A state variable is kept when perturbing it changes the learned value
//! function `V(s)` (eq. 18):
//! - [`run_algorithm2`] (Algorithm 2, REDUCESTATESPACE) rates every variable
//!   of an [`mes_env::ObsLayout`] at measured states and returns a
//!   [`RelevanceReport`] (JSON, a Figure 6 bar plot, a `[env] select = [...]`
//!   snippet for the run configs);
//! - [`select_state_space`] (Algorithm 1, SELECTSTATESPACE) retrains through
//!   a caller's [`StateSpaceTrainer`] until the state space stops shrinking;
//! - [`ValueFunction`]: closures, a V network ([`MlpValue`]) or the twin
//!   critics ([`TwinQValue`]).

mod config;
mod error;
mod plot;
mod relevance;
mod report;
mod selection;
mod value;

pub use config::StateSelConfig;
pub use error::StateSelError;
pub use relevance::run_algorithm2;
pub use report::{RelevanceReport, VarRelevance};
pub use selection::{SelectionOutcome, StateSpaceTrainer, Trained, select_state_space};
pub use value::{MlpValue, TwinQValue, ValueFunction};
