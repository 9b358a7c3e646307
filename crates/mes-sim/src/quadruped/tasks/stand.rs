//! The standing task: hold the nominal pose (r_stand, Table 2).

use std::path::Path;
use std::sync::Arc;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use super::reward_terms::{Targets, TaskReward};
use crate::error::SimError;
use crate::quadruped::kinematics::nominal_height;
use crate::quadruped::task::{Measurement, Outcome, ResetContext, Task};
use crate::quadruped::world::RobotState;

/// Starts at the nominal stance with joints perturbed by up to
/// `joint_noise` rad, the lowest foot 1 cm above the ground; terminates on
/// self-collision. The height target is the nominal stance's.
#[derive(Clone, Debug)]
pub struct Stand {
    reward: TaskReward,
    joint_noise: f64,
    height: f64,
}

impl Stand {
    /// `reward` is a TOML reward spec such as `configs/rewards/stand.toml`.
    pub fn new(reward: &Path, joint_noise: f64) -> Result<Self, SimError> {
        if !(joint_noise.is_finite() && (0.0..=0.5).contains(&joint_noise)) {
            return Err(SimError::config("task.joint_noise", joint_noise, "must be in [0, 0.5] rad"));
        }
        Ok(Self { reward: TaskReward::load(reward)?, joint_noise, height: f64::NAN })
    }
}

impl Task for Stand {
    fn name(&self) -> &str {
        "stand"
    }

    fn term_names(&self) -> &[Arc<str>] {
        self.reward.names()
    }

    fn max_reward(&self) -> f64 {
        self.reward.max_total()
    }

    fn set_regularisation_scale(&mut self, scale: f64) {
        self.reward.set_regularisation_scale(scale);
    }

    fn initial_state(&mut self, rng: &mut ChaCha8Rng, ctx: &ResetContext<'_>) -> RobotState {
        self.height = ctx.nominal_height;
        let noise = self.joint_noise;
        let q: [f64; 12] = std::array::from_fn(|i| {
            ctx.nominal_q[i] + if noise > 0.0 { rng.random_range(-noise..=noise) } else { 0.0 }
        });
        // 1 cm above the ground for the perturbed legs, not the nominal ones.
        let height = nominal_height(ctx.model, &q);
        RobotState {
            base_pose: Pose::translation(0.0, 0.0, (height + 0.01) as Real),
            base_linvel: Vector::ZERO,
            base_angvel: Vector::ZERO,
            q,
            qdot: [0.0; 12],
        }
    }

    fn evaluate(&mut self, m: &Measurement, terms: &mut [f64]) -> Outcome {
        let targets = Targets { vel: [0.0; 3], height: self.height };
        let reward = self.reward.evaluate(m, &targets, None, terms);
        Outcome { reward, terminated: m.contacts.self_collision }
    }
}
