//! The environment side of MES: a gymnasium-like [`Env`] trait with box
//! spaces, named observation layouts for state selection, wrappers
//! (time limit, random inputs, observation selection), a vector env, an
//! invariant checker, and Pendulum-v1 as the reference env.
//!
//! Depends on no other mes crate; simulators implement [`Env`] elsewhere.
//!
//! Pendulum-v1, the reference env: a seeded reset fixes the episode, the
//! reward is the sum of its named terms, and the time limit truncates (it
//! does not terminate) after 200 steps:
//!
//! ```
//! use mes_env::{Env, Pendulum};
//!
//! let mut env = Pendulum::v1();
//! let obs = env.reset(Some(3));
//! assert_eq!(obs, env.reset(Some(3)));
//! let mut steps = 0;
//! loop {
//!     let st = env.step(&[1.0]);
//!     steps += 1;
//!     assert!(env.observation_space().contains(&st.obs) && st.reward <= 0.0);
//!     let terms: f64 = st.info.reward_terms.iter().map(|(_, r)| r).sum();
//!     assert!((terms - st.reward).abs() < 1e-12);
//!     if st.truncated || st.terminated {
//!         assert!(st.truncated && !st.terminated);
//!         break;
//!     }
//! }
//! assert_eq!(steps, 200);
//! ```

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
