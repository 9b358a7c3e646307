//! mes-sim: rapier3d environments for Multi-Expert Synthesis, one folder
//! per robot.
//!
//! - The quadruped (`quadruped/`, its items re-exported here): the
//!   ANYmal-like [`QuadrupedModel`] in a [`World`], [`QuadrupedEnv`] running
//!   a [`Task`] of [`tasks`] under the 25 Hz / 400 Hz loop with the state
//!   catalogue of Figure 3 ([`catalogue::VARS`]), randomisation, pushes and
//!   faults from a [`QuadrupedConfig`]; the [`BaselineTrot`] whose gait
//!   cycle is the imitation [`Reference`], and [`play`].
//! - The dual-arm cell ([`dual_arm`]): two arms, a wall and a box, and
//!   [`dual_arm::DualArmEnv`].
//! - What both share: [`SimError`], the checked URDF reading, the rapier
//!   world's settings, an episode's step bookkeeping, and the [`Recorder`]
//!   of a [`Recording`] that `xtask play --html` draws.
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

pub mod dual_arm;
mod episode;
mod error;
mod physics;
mod quadruped;
mod recording;
mod urdf;

pub use error::SimError;
// The quadruped's items and modules (`catalogue`, `kinematics`, `model`,
// `reference`, `tasks`) stand at the root, where they were before the dual
// arm came.
pub use quadruped::*;
pub use recording::{
    Camera, Geometry, PushRecord, RECORDING_FORMAT, RECORDING_VERSION, Recorder, Recording, SeriesRecord, ShapeRecord,
    ShapeRole,
};
