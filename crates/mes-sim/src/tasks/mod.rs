//! The skills of section 5.3.1 as [`crate::Task`]s.

mod reward_terms;
mod stand;

pub use reward_terms::{Targets, TaskReward};
pub use stand::Stand;
