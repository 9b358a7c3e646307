//! mes-reward: the rewards of Multi-Expert Synthesis (section 3.2.3 and 3.3).
//!
//! - [`rbf`], [`rbf_vec`], [`rbf_one_sided`]: the Gaussian RBF kernel of eq. 11,
//!   with the width from a tolerance by [`kappa_from_tolerance`];
//!   [`indicator`] and [`contacts_match`] for 0/1 terms (eq. 13, section 5.3.2).
//! - [`WeightedReward`]: eq. 10, a weighted sum of named [`Term`]s that reports
//!   every term, so training logs can show each one.
//! - [`ImitationReward`]: eq. 13, joint position, velocity, end-effector and
//!   contact sub-rewards against a reference frame.
//! - [`Reward`]: eq. 12, `w_task r_task + w_imitation r_imitation`, loaded from
//!   a validated TOML [`RewardSpec`] (the shipped ones are in `configs/rewards/`).
//!
//! Every evaluation writes into preallocated buffers ([`RewardBreakdown`]) and
//! does not allocate, except to build an error.
//!
//! A reward of two RBF terms from its TOML form (as in `configs/rewards/`):
//! one on target pays 1, one at its tolerance pays `C` = 0.001 (eq. 11), and
//! the total is their weighted mean (eqs. 10 and 12, normalised):
//!
//! ```
//! use std::path::Path;
//! use mes_reward::{Reward, TermInput};
//!
//! let spec = r#"
//!     name = "hold"
//!     [task]
//!     weight = 1.0
//!     [[task.terms]]
//!     name = "height"
//!     weight = 3.0
//!     kernel = "rbf"
//!     tolerance = 0.2
//!     [[task.terms]]
//!     name = "velocity"
//!     weight = 1.0
//!     kernel = "rbf"
//!     tolerance = 0.5
//! "#;
//! let reward = Reward::from_toml_str(spec, Path::new("hold.toml"))?;
//! let mut out = reward.breakdown();
//! let inputs = [
//!     TermInput::Residual { desired: &[0.45], current: &[0.45] },
//!     TermInput::Residual { desired: &[0.0], current: &[0.5] },
//! ];
//! let total = reward.evaluate(&inputs, None, &mut out)?;
//! assert!((out.task_terms[0] - 1.0).abs() < 1e-12 && (out.task_terms[1] - 1e-3).abs() < 1e-12);
//! assert!((total - (3.0 * 1.0 + 1.0 * 1e-3) / 4.0).abs() < 1e-12);
//! # Ok::<(), mes_reward::RewardError>(())
//! ```

mod error;
mod imitation;
mod kernel;
mod reward;
mod spec;
mod weighted;

pub use error::RewardError;
pub use imitation::{ImitationInputs, ImitationReward, ImitationTerms};
pub use kernel::{
    DEFAULT_BOUNDARY_REWARD, contacts_match, indicator, kappa_from_tolerance, one_sided_residual, rbf,
    rbf_of_squared_norm, rbf_one_sided, rbf_vec,
};
pub use reward::{Reward, RewardBreakdown};
pub use spec::{ImitationSpec, KernelSpec, RewardSpec, SubRewardSpec, TaskSpec, TermSpec};
pub use weighted::{Kernel, Term, TermInput, WeightedReward};
