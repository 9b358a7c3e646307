//! Gait recovery (section 5.3.1, r_gr of Table 2): stand up from a prone or
//! supine pose and stand still.

use std::path::Path;
use std::sync::Arc;

use rand_chacha::ChaCha8Rng;

use super::reward_terms::{Targets, TaskReward};
use super::rsi::{DEFAULT_SIDE_SHARE, Fallen, fallen_state};
use crate::error::SimError;
use crate::quadruped::task::{Measurement, Outcome, ResetContext, Task};
use crate::quadruped::world::RobotState;

/// Starts prone (40%), supine (40%) or on a side (20%) with random joints;
/// terminates on legs colliding with each other only (the paper: on
/// self-collision; here a leg touching the base does not end the episode).
#[derive(Clone, Debug)]
pub struct GaitRecovery {
    reward: TaskReward,
    height: f64,
    side_share: f64,
}

impl GaitRecovery {
    /// `reward`: a TOML spec such as `configs/rewards/gait_recovery.toml`.
    pub fn new(reward: &Path) -> Result<Self, SimError> {
        Ok(Self { reward: TaskReward::load(reward)?, height: f64::NAN, side_share: DEFAULT_SIDE_SHARE })
    }

    /// Starts `side_share` of its episodes on a side (default 0.2), the
    /// rest prone and supine alike. Beyond the paper, for training: side
    /// starts are the hardest, and the evaluation suites keep the default.
    pub fn with_side_share(mut self, side_share: f64) -> Result<Self, SimError> {
        if !(0.0..=1.0).contains(&side_share) {
            return Err(SimError::config("task.side_share", side_share, "must be in [0, 1]"));
        }
        self.side_share = side_share;
        Ok(self)
    }
}

impl GaitRecovery {
    /// Takes the standing height target from `ctx`.
    pub(crate) fn prepare(&mut self, ctx: &ResetContext<'_>) {
        self.height = ctx.nominal_height;
    }
}

impl Task for GaitRecovery {
    fn name(&self) -> &str {
        "gait_recovery"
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
        self.prepare(ctx);
        let pose = Fallen::draw_with_sides(rng, self.side_share);
        fallen_state(rng, ctx, pose)
    }

    fn evaluate(&mut self, m: &Measurement, terms: &mut [f64]) -> Outcome {
        let reward = self.reward.evaluate(m, &Targets { vel: [0.0; 3], height: self.height }, None, terms);
        // Legs tangled in each other only: a thigh brushing the base box is
        // what rolling over does with this model's coarse shapes (ANYmal's
        // hip offsets keep its thighs clear), and ending on it ended almost
        // every get-up attempt within a few steps.
        Outcome { reward, terminated: m.contacts.legs_collide }
    }
}
