//! The dual-arm cell of section 5.3.2: two arms of Franka Panda proportions
//! ([`ArmModel`], with damped-least-squares IK) facing each other across a
//! table, a wall and a box ([`Cell`]), each arm held by the 400 Hz PD loop
//! of mes-pd ([`ArmControl`]), and a scripted controller that tilts the box
//! against the wall and grasps and lifts it ([`BaselineDualArm`],
//! [`run_baseline`]); the pregrasp, grasp and cooperative tasks behind
//! mes-env's `Env` trait ([`DualArmEnv`], [`DualArmConfig`], [`DualArmTask`])
//! with the state catalogue of [`catalogue::VARS`].

mod baseline;
pub mod catalogue;
mod cell;
mod cell_config;
mod control;
mod env;
mod env_config;
mod model;
mod randomisation;
mod rollout;
mod scene;
mod task;

pub use baseline::{BaselineConfig, BaselineDualArm, GraspAt, Phase, ToolMapper, ToolTarget};
pub use cell::{ArmCollisions, Cell, Side};
pub use cell_config::{CellConfig, CellObject, CellSupport};
pub use control::{ArmControl, arm_joint_configs};
pub use env::DualArmEnv;
pub use env_config::{ActionRanges, DualArmConfig, GraspStart, SensorNoise};
pub use model::{ARM_JOINTS, ArmJoint, ArmModel, IkConfig, IkResult};
pub use randomisation::CellRanges;
pub use rollout::{
    DualArmSample, DualArmSummary, HOLD_FLOOR_S, LIFT_FLOOR_M, TILT_FLOOR_DEG, ready_cell, run_baseline, sample,
    summarise,
};
pub use task::{DualArmMeasurement, DualArmReward, DualArmTargets, DualArmTask};

#[cfg(test)]
mod env_tests;
#[cfg(test)]
mod tests;
