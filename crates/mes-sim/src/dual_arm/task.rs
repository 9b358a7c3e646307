//! The dual-arm skills of section 5.3.2 and their rewards (from
//! `configs/rewards/`): each task term name maps to a quantity measured in
//! the cell, weighted by eq. 10.

use std::path::Path;
use std::sync::Arc;

use mes_reward::{Reward, RewardBreakdown, TermInput};
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// Which skill an env trains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DualArmTask {
    /// The pregrasp arm tilts the box against the wall (action: its end
    /// effector's pose, 6); the grasp arm waits at its ready pose.
    Pregrasp,
    /// The grasp arm grasps the tilted box (action: its pose and the two
    /// fingers, 8) while a scripted pregrasp arm holds the tilt.
    Grasp,
    /// Both arms (14 actions): tilt, then grasp and lift (stage 2 of MES).
    Cooperative,
}

impl DualArmTask {
    pub fn name(self) -> &'static str {
        match self {
            Self::Pregrasp => "pregrasp",
            Self::Grasp => "grasp",
            Self::Cooperative => "cooperative",
        }
    }

    /// Actions: the pregrasp pose (6), then the grasp pose (6) and fingers (2).
    pub fn action_dim(self) -> usize {
        match self {
            Self::Pregrasp => 6,
            Self::Grasp => 8,
            Self::Cooperative => 14,
        }
    }

    pub fn moves_pregrasp_arm(self) -> bool {
        self != Self::Grasp
    }

    pub fn moves_grasp_arm(self) -> bool {
        self != Self::Pregrasp
    }
}

/// What the rewards read after a policy step (true state, SI units).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DualArmMeasurement {
    /// The box's pitch, rad, and the rise of its centre above the start, m.
    pub pitch: f64,
    pub lift: f64,
    /// The pregrasp end effector touches the box; each finger does.
    pub pusher_contact: bool,
    pub finger_contact: [bool; 2],
    /// The grasp tool point and the grasp position `p_d` on the box, world, m.
    pub grasp_tool: [f64; 3],
    pub grasp_goal: [f64; 3],
    /// Joint velocities of both arms and the fingers (16), rad/s and m/s.
    pub qdot: Vec<f64>,
}

/// The quantity behind a term name (`<quantity>` or `<quantity>.<label>`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Quantity {
    /// `ee_contact`: the pregrasp end effector on the box (indicator).
    EeContact,
    /// `object_pitch`: desired pitch vs the box's pitch, rad.
    ObjectPitch,
    /// `finger_contact`: both fingers on the box (indicator).
    FingerContact,
    /// `ef_position`: the grasp tool point vs `p_d`, m.
    EfPosition,
    /// `object_lift`: desired rise vs the box's rise, m.
    ObjectLift,
    /// `reg_joint_velocity`: all joint velocities, target 0.
    JointVel,
}

const KNOWN: &str = "ee_contact, object_pitch, finger_contact, ef_position, object_lift, reg_joint_velocity";

/// Targets of the residual terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DualArmTargets {
    /// `theta_d`, rad (45 deg, section 5.3.2).
    pub pitch: f64,
    /// The rise a lift aims at, m (0.05).
    pub lift: f64,
}

/// A dual-arm reward ready to evaluate; reports weighted terms.
#[derive(Clone, Debug)]
pub struct DualArmReward {
    reward: Reward,
    quantities: Vec<Quantity>,
    names: Vec<Arc<str>>,
    breakdown: RewardBreakdown,
}

impl DualArmReward {
    /// Reads a reward spec such as `configs/rewards/pregrasp.toml`; fails on
    /// a term this cell cannot measure, naming the file and the term.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let reward = Reward::load(path)?;
        if reward.imitation().is_some() {
            return Err(SimError::Config {
                file: path.display().to_string(),
                field: "imitation".into(),
                value: "present".into(),
                reason: "the dual-arm tasks have no imitation reward".into(),
            });
        }
        let mut quantities = Vec::new();
        for (i, term) in reward.task().terms().iter().enumerate() {
            quantities.push(match term.name().split('.').next().unwrap_or_default() {
                "ee_contact" => Quantity::EeContact,
                "object_pitch" => Quantity::ObjectPitch,
                "finger_contact" => Quantity::FingerContact,
                "ef_position" => Quantity::EfPosition,
                "object_lift" => Quantity::ObjectLift,
                "reg_joint_velocity" => Quantity::JointVel,
                other => {
                    return Err(SimError::Config {
                        file: path.display().to_string(),
                        field: format!("task.terms[{i}].name"),
                        value: format!("{other:?}"),
                        reason: format!("not a dual-arm quantity (optionally `<quantity>.<label>`); known: {KNOWN}"),
                    });
                }
            });
        }
        let names =
            reward.task().terms().iter().map(|t| Arc::from(format!("{}.{}", reward.name(), t.name()))).collect();
        let breakdown = reward.breakdown();
        Ok(Self { reward, quantities, names, breakdown })
    }

    /// `<reward>.<term>`, in the order [`DualArmReward::evaluate`] fills.
    pub fn names(&self) -> &[Arc<str>] {
        &self.names
    }

    /// The most a step can earn.
    pub fn max_total(&self) -> f64 {
        self.reward.max_total()
    }

    /// Eq. 10 on `m`; writes the weighted terms (summing to the return value).
    pub fn evaluate(&mut self, m: &DualArmMeasurement, targets: &DualArmTargets, terms: &mut [f64]) -> f64 {
        const ZERO: [f64; 2 * super::model::ARM_JOINTS + 2] = [0.0; 2 * super::model::ARM_JOINTS + 2];
        let zero = &ZERO[..m.qdot.len()];
        let both = m.finger_contact[0] && m.finger_contact[1];
        let inputs: Vec<TermInput<'_>> = self
            .quantities
            .iter()
            .map(|q| match q {
                Quantity::EeContact => TermInput::Indicator(m.pusher_contact),
                Quantity::ObjectPitch => TermInput::Residual {
                    desired: std::slice::from_ref(&targets.pitch),
                    current: std::slice::from_ref(&m.pitch),
                },
                Quantity::FingerContact => TermInput::Indicator(both),
                Quantity::EfPosition => TermInput::Residual { desired: &m.grasp_goal, current: &m.grasp_tool },
                Quantity::ObjectLift => TermInput::Residual {
                    desired: std::slice::from_ref(&targets.lift),
                    current: std::slice::from_ref(&m.lift),
                },
                Quantity::JointVel => TermInput::Residual { desired: zero, current: &m.qdot },
            })
            .collect();
        self.reward.evaluate(&inputs, None, &mut self.breakdown).expect("inputs are built to match the reward's terms");
        let tw = self.reward.task_scale();
        for (i, t) in self.reward.task().terms().iter().enumerate() {
            terms[i] = tw * t.weight() * self.breakdown.task_terms[i];
        }
        terms[..self.names.len()].iter().sum()
    }
}
