//! mes-sim: rapier3d environments for Multi-Expert Synthesis.
//!
//! - [`QuadrupedModel`]: an ANYmal-like robot read from URDF
//!   (`assets/quadruped/quadruped.urdf`) and checked.
//! - [`World`]: one rapier world with the robot and a [`Scene`]; impulse or
//!   multibody joints ([`JointModel`]), joint torques, contacts, explosions.
//! - [`QuadrupedEnv`]: a [`Task`] behind mes-env's `Env` trait: the 25 Hz
//!   policy / 400 Hz PD loop of mes-pd, the state catalogue of Figure 3
//!   ([`catalogue::VARS`]), dynamics randomisation (Table 1), pushes, sensor
//!   and actuator faults, all from a [`QuadrupedConfig`].
//! - [`tasks`]: the skills of section 5.3.1 (stand, gait recovery, trot by
//!   imitation, robust locomotion) and their TOML form.
//! - [`BaselineTrot`]: the model-based trotting controller, whose gait cycle
//!   is the imitation [`Reference`] and the baseline of section 6.1; [`play`]
//!   runs it (or a policy) for a while; a [`Recorder`] keeps what it did as
//!   a [`Recording`] that `xtask play --html` draws.
//!
//! The quadruped standing still: one 25 Hz step of the zero action (the
//! nominal stance) runs 16 PD ticks at 400 Hz and earns the stand reward:
//!
//! ```
//! use std::path::Path;
//! use mes_env::{Catalogue, Env};
//! use mes_sim::tasks::Stand;
//! use mes_sim::{QuadrupedConfig, QuadrupedEnv};
//!
//! let reward = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/stand.toml");
//! let mut env = QuadrupedEnv::new(QuadrupedConfig::default(), Box::new(Stand::new(&reward, 0.0)?))?;
//! let obs = env.reset(Some(0));
//! assert_eq!(obs.len(), env.layout().dim());
//! let st = env.step(&[0.0; 12]);
//! assert!(!st.terminated && !st.info.unstable && (env.measurement().time_s - 0.04).abs() < 1e-9);
//! assert!(st.reward > 0.5 * env.task().max_reward() && st.reward <= env.task().max_reward());
//! # Ok::<(), mes_sim::SimError>(())
//! ```

mod action_map;
mod baseline_trot;
pub mod catalogue;
mod config;
pub mod dual_arm;
mod env;
mod error;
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
pub use baseline_trot::{BaselineTrot, TrotConfig};
pub use config::{ControlConfig, CurriculumStage, ObservationConfig, QuadrupedConfig, RandomisationConfig};
pub use env::QuadrupedEnv;
pub use error::SimError;
pub use faults::{ActuatorFault, FaultConfig, FaultKind, SensorFault};
pub use model::{JointSpec, QuadrupedModel};
pub use push::PushConfig;
pub use randomisation::{DynamicsSample, Randomisation};
pub use recording::{
    Camera, Geometry, PushRecord, RECORDING_FORMAT, RECORDING_VERSION, Recorder, Recording, SeriesRecord, ShapeRecord,
    ShapeRole,
};
pub use reference::{Reference, ReferenceFrame};
pub use rollout::{PlaySummary, play, play_observed};
pub use scene::Scene;
pub use sensors::{CONTACT_FORCE_THRESHOLD, RawSignals};
pub use task::{Measurement, Outcome, ResetContext, Task};
pub use world::{ContactSummary, JointModel, PhysicsConfig, RobotState, World};

#[cfg(test)]
mod mapping_tests;
#[cfg(test)]
mod tests;
