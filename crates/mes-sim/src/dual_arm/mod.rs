//! The dual-arm cell of section 5.3.2: two arms of Franka Panda proportions
//! ([`ArmModel`], with damped-least-squares IK) facing each other across a
//! table, a wall and a box ([`Cell`]), each arm held by the 400 Hz PD loop
//! of mes-pd ([`ArmControl`]).

mod arm;
mod cell;
mod control;

pub use arm::{ARM_JOINTS, ArmJoint, ArmModel, IkConfig, IkResult};
pub use cell::{Cell, CellConfig, Side};
pub use control::{ArmControl, arm_joint_configs};

#[cfg(test)]
mod tests;
