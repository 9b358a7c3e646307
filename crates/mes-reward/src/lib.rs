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
