//! Both arms under one 25 Hz / 400 Hz loop of mes-pd (eq. 1, the same
//! Butterworth filtering as the quadruped): the pregrasp arm's 7 joints,
//! then the grasp arm's 7 joints and 2 fingers, as one [`Plant`].

use mes_pd::{JointConfig, JointLimits, LoopConfig, MultiRateLoop, PdGains, Plant};

use super::cell::{Cell, Side};
use super::model::{ARM_JOINTS, ArmModel};
use crate::error::SimError;

/// Joint-impedance gains of the arm joints (N m/rad, N m s/rad), stiffer
/// near the base than at the wrist: explicit PD at 400 Hz stays stable while
/// `kd dt / I` < 2 and `kp dt^2 / I` < 1 for the joint's inertia I.
/// The pregrasp arm is compliant, so that pressing into the box is a force
/// (its tilt works by that press); the grasp arm is stiff, to place the
/// fingers within millimetres.
const KP_COMPLIANT: [f64; ARM_JOINTS] = [300.0, 300.0, 300.0, 300.0, 60.0, 40.0, 15.0];
const KD_COMPLIANT: [f64; ARM_JOINTS] = [15.0, 15.0, 15.0, 15.0, 2.0, 1.5, 0.6];
const KP_STIFF: [f64; ARM_JOINTS] = [600.0, 600.0, 600.0, 600.0, 200.0, 200.0, 100.0];
const KD_STIFF: [f64; ARM_JOINTS] = [30.0, 30.0, 30.0, 30.0, 4.0, 4.0, 1.0];
/// Finger gains (N/m, N s/m): a 15 g finger.
const FINGER_KP: f64 = 400.0;
const FINGER_KD: f64 = 3.0;

/// The PD joints of one arm model: its limits from the URDF (targets
/// inside the joint range, torques within effort, targets changing no
/// faster than the joint's speed limit); the compliant gains for an arm
/// without fingers, the stiff ones for the one with a hand.
pub fn arm_joint_configs(model: &ArmModel) -> Vec<JointConfig> {
    let (kp, kd) = if model.fingers().is_some() { (KP_STIFF, KD_STIFF) } else { (KP_COMPLIANT, KD_COMPLIANT) };
    let arm = model.joints().iter().zip(kp.into_iter().zip(kd)).map(|(j, (kp, kd))| (j, kp, kd));
    let fingers = model.fingers().into_iter().flatten().map(|j| (j, FINGER_KP, FINGER_KD));
    arm.chain(fingers)
        .map(|(j, kp, kd)| JointConfig {
            name: j.name.clone(),
            gains: PdGains { kp, kd },
            limits: JointLimits { q_min: j.lower, q_max: j.upper, tau_max: j.effort, rate_max: j.velocity },
        })
        .collect()
}

/// The multi-rate loop of both arms.
#[derive(Debug)]
pub struct ArmControl {
    control: MultiRateLoop,
    /// Joints of the pregrasp arm (7); the grasp arm's follow.
    split: usize,
    grip: f64,
    buf: Vec<f64>,
}

struct CellPlant<'a> {
    cell: &'a mut Cell,
    split: usize,
    /// Closing force on each finger, N, on top of the PD (the Franka
    /// gripper's force-controlled grasp).
    grip: f64,
    buf: &'a mut Vec<f64>,
}

impl Plant for CellPlant<'_> {
    fn read(&mut self, q: &mut [f64], qdot: &mut [f64]) {
        let (q0, q1) = q.split_at_mut(self.split);
        let (v0, v1) = qdot.split_at_mut(self.split);
        self.cell.arm_state(Side::Pregrasp, q0, v0);
        self.cell.arm_state(Side::Grasp, q1, v1);
    }

    fn apply(&mut self, tau: &[f64]) {
        self.cell.apply(Side::Pregrasp, &tau[..self.split]);
        if self.grip == 0.0 {
            return self.cell.apply(Side::Grasp, &tau[self.split..]);
        }
        self.buf.clear();
        self.buf.extend_from_slice(&tau[self.split..]);
        let n = self.buf.len();
        if n > ARM_JOINTS {
            for f in &mut self.buf[ARM_JOINTS..] {
                // Closing is towards q = 0 on both fingers; the sum stays within the 100 N limit.
                *f = (*f - self.grip).max(-100.0);
            }
        }
        self.cell.apply(Side::Grasp, self.buf);
    }

    fn step(&mut self) {
        self.cell.step();
    }
}

impl ArmControl {
    pub fn new(pregrasp: &ArmModel, grasp: &ArmModel, config: &LoopConfig) -> Result<Self, SimError> {
        let joints: Vec<JointConfig> =
            arm_joint_configs(pregrasp).into_iter().chain(arm_joint_configs(grasp)).collect();
        let split = pregrasp.joints().len();
        Ok(Self { control: MultiRateLoop::new(config, &joints)?, split, grip: 0.0, buf: Vec::new() })
    }

    /// Starts holding the cell's current joint positions.
    pub fn reset(&mut self, cell: &mut Cell) {
        self.control.reset(&mut CellPlant { cell, split: self.split, grip: self.grip, buf: &mut self.buf });
    }

    /// One 25 Hz step towards joint targets (pregrasp arm, then grasp arm
    /// with its fingers): 16 PD ticks of the cell.
    pub fn step(&mut self, cell: &mut Cell, targets: &[f64]) -> Result<(), SimError> {
        let mut plant = CellPlant { cell, split: self.split, grip: self.grip, buf: &mut self.buf };
        Ok(self.control.policy_step(&mut plant, targets)?)
    }

    /// A closing force on each finger (N, 0 to 70) on top of the PD, as
    /// the Franka gripper's grasp command gives: 0 opens to position control.
    pub fn set_grip_force(&mut self, newtons: f64) {
        self.grip = newtons.clamp(0.0, 70.0);
    }

    /// Filtered joint positions and velocities, both arms.
    pub fn observation(&self) -> (&[f64], &[f64]) {
        self.control.observation()
    }

    pub fn dof(&self) -> usize {
        self.control.dof()
    }
}
