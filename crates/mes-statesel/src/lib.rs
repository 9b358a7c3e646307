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
//!
//! Algorithm 2 on a value function that reads only the first of two
//! variables: that one is required, the other has relevance exactly 0:
//!
//! ```
//! use mes_env::ObsLayout;
//! use mes_nn::seeded_rng;
//! use mes_statesel::{StateSelConfig, run_algorithm2};
//!
//! let layout = ObsLayout::from_pairs(&[("angle", 1), ("noise", 1)])?;
//! let states: Vec<Vec<f32>> = (0..50).map(|i| vec![i as f32 / 25.0 - 1.0, (i % 7) as f32 / 7.0]).collect();
//! let mut v = |s: &[f32]| 2.0 + f64::from(s[0]); // V(s) ignores `noise`
//! let config = StateSelConfig { measured_states: 50, perturbations: 10, ..StateSelConfig::default() };
//! let report = run_algorithm2(&config, &mut v, &states, &layout, &mut seeded_rng(0))?;
//! assert!(report.vars[0].mean_relevance > 0.05 && report.vars[1].mean_relevance == 0.0);
//! assert_eq!(report.required_vars(), ["angle"]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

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
