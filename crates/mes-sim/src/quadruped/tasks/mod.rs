//! The skills of section 5.3.1 as [`crate::Task`]s, and their TOML form.

mod config;
mod gait_recovery;
mod reward_terms;
mod robust;
mod rsi;
mod stand;
mod trot;

pub use config::TaskConfig;
pub use gait_recovery::GaitRecovery;
pub use reward_terms::{Targets, TaskReward};
pub use robust::{FALLEN_HEIGHT, FALLEN_TILT, RobustLocomotion, RobustStarts, is_fallen};
pub use rsi::{Fallen, fallen_state, reference_state, standing_state};
pub use stand::Stand;
pub use trot::{Trot, locomotion_terminated};

#[cfg(test)]
mod reward_sanity_tests;
#[cfg(test)]
mod tests;
