//! The ANYmal-like quadruped of section 5.3.1; the crate root re-exports
//! all of it.
//!
//! - [`QuadrupedModel`]: the robot read from URDF and checked.
//! - [`World`]: one rapier world with the robot and a [`Scene`]; impulse or
//!   multibody joints ([`JointModel`]), joint torques, contacts, explosions;
//!   [`kinematics`] places its links for a [`RobotState`].
//! - [`QuadrupedEnv`]: a [`Task`] behind mes-env's `Env` trait: the 25 Hz
//!   policy / 400 Hz PD loop of mes-pd, the state catalogue of Figure 3
//!   ([`catalogue::VARS`]), dynamics randomisation (Table 1), pushes, sensor
//!   and actuator faults, all from a [`QuadrupedConfig`].
//! - [`ControlStack`]: the env's filters, loop and observation driven by
//!   measured [`TickInput`]s instead of a world (a robot, another simulator).
//! - [`tasks`]: the skills (stand, gait recovery, trot by imitation, robust
//!   locomotion) and their TOML form.
//! - [`BaselineTrot`]: the model-based trot, whose gait cycle is the
//!   imitation [`Reference`]; [`play`] runs it (or a policy) for a while.

mod action_map;
mod baseline;
pub mod catalogue;
mod config;
mod control_stack;
mod env;
mod faults;
pub mod kinematics;
pub mod model;
mod push;
mod randomisation;
mod recording;
pub mod reference;
mod rollout;
mod scene;
mod sensors;
mod task;
pub mod tasks;
mod world;

pub use action_map::ActionMap;
pub use baseline::{BaselineTrot, TrotConfig};
pub use config::{ControlConfig, CurriculumStage, ObservationConfig, QuadrupedConfig, RandomisationConfig};
pub use control_stack::{ControlStack, TickInput, TickRecord};
pub use env::QuadrupedEnv;
pub use faults::{ActuatorFault, FaultConfig, FaultKind, SensorFault};
pub use model::{JointSpec, QuadrupedModel};
pub use push::PushConfig;
pub use randomisation::{DynamicsSample, Randomisation};
pub use reference::{Reference, ReferenceFrame};
pub use rollout::{PlaySummary, play, play_observed};
pub use scene::Scene;
pub use sensors::{CONTACT_FORCE_THRESHOLD, RawSignals};
pub use task::{Measurement, Outcome, ResetContext, Task};
pub use world::{ContactSummary, JointModel, PhysicsConfig, RobotState, World};

#[cfg(test)]
mod control_stack_tests;
#[cfg(test)]
mod mapping_tests;
#[cfg(test)]
mod tests;
