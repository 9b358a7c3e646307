//! The environment side of MES: a gymnasium-like [`Env`] trait with box
//! spaces, named observation layouts for state selection, wrappers
//! (time limit, random inputs, observation selection), a vector env, an
//! invariant checker, and Pendulum-v1 as the reference env.
//!
//! Depends on no other mes crate; simulators implement [`Env`] elsewhere.

mod check;
mod env;
mod error;
mod layout;
pub mod pendulum;
mod random_inputs;
mod select;
mod space;
mod time_limit;
mod vec_env;

#[cfg(test)]
mod testing;

pub use check::{check_catalogue, check_env};
pub use env::{Env, Info, Step};
pub use error::EnvError;
pub use layout::{Catalogue, ObsLayout, ObsSelection, StateVar};
pub use pendulum::Pendulum;
pub use random_inputs::RandomInputs;
pub use select::SelectObs;
pub use space::BoxSpace;
pub use time_limit::TimeLimit;
pub use vec_env::VecEnv;
