//! Turns a mes-reward [`Reward`] (Table 2, from `configs/rewards/`) into
//! numbers for a quadruped step: each task term name maps to a measured
//! quantity and its target.

use std::path::Path;
use std::sync::Arc;

use mes_reward::{ImitationInputs, Reward, RewardBreakdown, TermInput};

use crate::error::SimError;
use crate::quadruped::task::Measurement;

/// The quantity behind a task term name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Quantity {
    /// `x_vel`, `y_vel`, `z_vel`: base velocity, body frame, m/s.
    Vel(usize),
    /// `z_pos`: base height, m.
    Height,
    /// `gravity`: unit gravity in the body frame, target (0, 0, -1).
    Gravity,
    /// `reg_joint_velocity`: all joint velocities, target 0.
    JointVel,
    /// `reg_joint_torque`: all joint torques, target 0.
    JointTorque,
}

const KNOWN: &str = "x_vel, y_vel, z_vel, z_pos, gravity, reg_joint_velocity, reg_joint_torque";

/// Targets a task sets per step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Targets {
    /// Desired base velocity, body frame, m/s.
    pub vel: [f64; 3],
    /// Desired base height, m.
    pub height: f64,
}

/// A reward ready to evaluate on [`Measurement`]s; reports weighted terms.
#[derive(Clone, Debug)]
pub struct TaskReward {
    reward: Reward,
    quantities: Vec<Quantity>,
    names: Vec<Arc<str>>,
    breakdown: RewardBreakdown,
    /// Curriculum factor on the `reg_*` terms (section 3.2.4), in [0, 1].
    reg_scale: f64,
}

impl TaskReward {
    pub fn load(path: &Path) -> Result<Self, SimError> {
        Self::new(Reward::load(path)?, path)
    }

    /// Fails when a task term has a name this crate cannot measure.
    pub fn new(reward: Reward, file: &Path) -> Result<Self, SimError> {
        let mut quantities = Vec::new();
        for (i, term) in reward.task().terms().iter().enumerate() {
            // `<quantity>.<label>` measures the quantity again under another
            // weight, tolerance or gate (e.g. `gravity.ungated`).
            let quantity = term.name().split('.').next().unwrap_or_default();
            quantities.push(match quantity {
                "x_vel" => Quantity::Vel(0),
                "y_vel" => Quantity::Vel(1),
                "z_vel" => Quantity::Vel(2),
                "z_pos" => Quantity::Height,
                "gravity" => Quantity::Gravity,
                "reg_joint_velocity" => Quantity::JointVel,
                "reg_joint_torque" => Quantity::JointTorque,
                other => {
                    return Err(SimError::Config {
                        file: file.display().to_string(),
                        field: format!("task.terms[{i}].name"),
                        value: format!("{other:?}"),
                        reason: format!("not a quadruped quantity (optionally `<quantity>.<label>`); known: {KNOWN}"),
                    });
                }
            });
        }
        let mut names: Vec<Arc<str>> =
            reward.task().terms().iter().map(|t| Arc::from(format!("{}.{}", reward.name(), t.name()))).collect();
        if reward.imitation().is_some() {
            for sub in ["q", "qdot", "eef", "contact"] {
                names.push(Arc::from(format!("{}.imitation.{sub}", reward.name())));
            }
        }
        let breakdown = reward.breakdown();
        Ok(Self { reward, quantities, names, breakdown, reg_scale: 1.0 })
    }

    pub fn reward(&self) -> &Reward {
        &self.reward
    }

    /// Term names as reported in `info`: `<reward>.<term>`, then
    /// `<reward>.imitation.<part>`.
    pub fn names(&self) -> &[Arc<str>] {
        &self.names
    }

    /// Sum of weights: the most a step can earn.
    pub fn max_total(&self) -> f64 {
        self.reward.max_total()
    }

    /// Scales the regularisation terms' weights (curricula); `scale` in [0, 1]
    /// keeps every reward within [0, sum of weights].
    pub fn set_regularisation_scale(&mut self, scale: f64) {
        self.reg_scale = scale.clamp(0.0, 1.0);
    }

    /// Evaluates eq. 12; writes the weighted terms (summing to the return value).
    pub fn evaluate(
        &mut self,
        m: &Measurement,
        targets: &Targets,
        imitation: Option<&ImitationInputs<'_>>,
        terms: &mut [f64],
    ) -> f64 {
        const DOWN: [f64; 3] = [0.0, 0.0, -1.0];
        const ZERO: [f64; 12] = [0.0; 12];
        let inputs: Vec<TermInput<'_>> = self
            .quantities
            .iter()
            .map(|q| match *q {
                Quantity::Vel(k) => TermInput::Residual {
                    desired: std::slice::from_ref(&targets.vel[k]),
                    current: std::slice::from_ref(&m.lin_vel[k]),
                },
                Quantity::Height => TermInput::Residual {
                    desired: std::slice::from_ref(&targets.height),
                    current: std::slice::from_ref(&m.base_pos[2]),
                },
                Quantity::Gravity => TermInput::Residual { desired: &DOWN, current: &m.gravity },
                Quantity::JointVel => TermInput::Residual { desired: &ZERO, current: &m.qdot },
                Quantity::JointTorque => TermInput::Residual { desired: &ZERO, current: &m.torque },
            })
            .collect();
        self.reward
            .evaluate(&inputs, imitation, &mut self.breakdown)
            .expect("inputs are built to match the reward's terms");
        let b = &self.breakdown;
        let tw = self.reward.task_scale();
        let n = self.quantities.len();
        for (i, t) in self.reward.task().terms().iter().enumerate() {
            let scale = if t.name().starts_with("reg_") { self.reg_scale } else { 1.0 };
            terms[i] = scale * tw * t.weight() * b.task_terms[i];
        }
        if let (Some((_, im)), Some(parts)) = (self.reward.imitation(), b.imitation) {
            let w = self.reward.imitation_scale();
            let sub = im.weights();
            let values = [parts.q, parts.qdot, parts.eef, parts.contact];
            for k in 0..4 {
                terms[n + k] = w * sub[k] * values[k];
            }
        }
        terms[..self.names.len()].iter().sum()
    }
}
