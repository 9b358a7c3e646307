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
    /// `yaw_rate`: base angular velocity about the body's z axis, rad/s,
    /// target 0 (the reference trots straight). Beyond the paper's terms: a
    /// body-frame `x_vel` alone pays as well for trotting in a circle.
    YawRate,
    /// `z_pos`: base height, m.
    Height,
    /// `gravity`: unit gravity in the body frame, target (0, 0, -1).
    Gravity,
    /// `reg_joint_velocity`: all joint velocities, target 0.
    JointVel,
    /// `reg_joint_torque`: all joint torques, target 0.
    JointTorque,
}

const KNOWN: &str = "x_vel, y_vel, z_vel, yaw_rate, z_pos, gravity, reg_joint_velocity, reg_joint_torque";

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
                "yaw_rate" => Quantity::YawRate,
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
        const STILL: f64 = 0.0;
        let inputs: Vec<TermInput<'_>> = self
            .quantities
            .iter()
            .map(|q| match *q {
                Quantity::Vel(k) => TermInput::Residual {
                    desired: std::slice::from_ref(&targets.vel[k]),
                    current: std::slice::from_ref(&m.lin_vel[k]),
                },
                Quantity::YawRate => TermInput::Residual {
                    desired: std::slice::from_ref(&STILL),
                    current: std::slice::from_ref(&m.ang_vel[2]),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `yaw_rate` pays for trotting straight: at the 0.24 rad/s a trot
    /// learned from scratch turned at, the term keeps a fifth of its
    /// weight; at 0 all of it. Other terms do not see the yaw rate.
    #[test]
    fn the_yaw_rate_term_pays_for_going_straight() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/locomotion_straight.toml");
        let mut reward = TaskReward::load(&path).unwrap();
        let i = reward.names().iter().position(|n| &**n == "locomotion.yaw_rate").unwrap();
        let targets = Targets { vel: [0.47, 0.0, 0.0], height: 0.45 };
        let mut terms = vec![0.0; reward.names().len()];
        let mut at = |yaw_rate: f64| {
            let m = Measurement { ang_vel: [0.0, 0.0, yaw_rate], gravity: [0.0, 0.0, -1.0], ..Measurement::default() };
            let (z12, z4) = ([0.0; 12], [false; 4]);
            let im = ImitationInputs {
                q_ref: &z12,
                q: &z12,
                qdot_ref: &z12,
                qdot: &z12,
                eef_ref: &z12,
                eef: &z12,
                contact_ref: &z4,
                contact: &z4,
            };
            let total = reward.evaluate(&m, &targets, Some(&im), &mut terms);
            (terms[i], total - terms[i])
        };
        let (straight, rest_straight) = at(0.0);
        let (turning, rest_turning) = at(0.24);
        assert!((rest_straight - rest_turning).abs() < 1e-12, "{rest_straight} vs {rest_turning}");
        let full = straight;
        assert!(full > 0.0 && (turning / full - (-27.631 * 0.24f64.powi(2)).exp()).abs() < 1e-3, "{turning} of {full}");
        let err = TaskReward::new(
            mes_reward::Reward::from_toml_str("name = \"r\"\n[task]\nweight = 1.0\n[[task.terms]]\nname = \"yaw\"\nweight = 1.0\nkernel = \"rbf\"\ntolerance = 1.0\n", &path).unwrap(),
            &path,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("yaw_rate"), "{err}");
    }
}
