//! Trotting by imitation (sections 3.3 and 5.3.1, r_loco of Table 2):
//! `0.3 r_task + 0.7 r_imitation` against the baseline trot's reference.

use std::path::Path;
use std::sync::Arc;

use mes_reward::ImitationInputs;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::reward_terms::{Targets, TaskReward};
use super::rsi::reference_state;
use crate::error::SimError;
use crate::quadruped::reference::Reference;
use crate::quadruped::task::{Measurement, Outcome, ResetContext, Task};
use crate::quadruped::world::RobotState;

/// Locomotion's early termination (section 5.3.1): self-collision, a link
/// other than a foot on the ground, or the base below 0.25 m.
pub fn locomotion_terminated(m: &Measurement) -> bool {
    m.contacts.self_collision || m.contacts.non_foot_links_on_scene != 0 || m.base_pos[2] < 0.25
}

/// Starts in a uniformly drawn reference frame (RSI) at its phase; the phase
/// vector of eq. 14 follows the reference period.
#[derive(Clone, Debug)]
pub struct Trot {
    reward: TaskReward,
    reference: Arc<Reference>,
    start_time_s: f64,
}

impl Trot {
    /// `reward` must have an imitation part (`configs/rewards/locomotion.toml`).
    pub fn new(reward: &Path, reference: Arc<Reference>) -> Result<Self, SimError> {
        let reward = TaskReward::load(reward)?;
        if reward.reward().imitation().is_none() {
            return Err(SimError::config(
                "task.reward",
                reward.reward().name(),
                "the trot task imitates: its reward needs an [imitation] part",
            ));
        }
        Ok(Self { reward, reference, start_time_s: 0.0 })
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The imitation reward's weighted share of this step's `terms`, over
    /// its maximum (1 = perfect imitation).
    pub fn imitation_fraction(&self, terms: &[f64]) -> f64 {
        let (_, im) = self.reward.reward().imitation().expect("checked in new");
        let n = self.reward.reward().task().len();
        terms[n..n + 4].iter().sum::<f64>() / (self.reward.reward().imitation_scale() * im.max_total())
    }

    pub(crate) fn evaluate_reward(&mut self, m: &Measurement, terms: &mut [f64]) -> f64 {
        let f = self.reference.at(m.time_s / self.reference.period_s());
        let eef_ref = f.foot_pos.as_flattened();
        let eef = m.foot_pos.as_flattened();
        let inputs = ImitationInputs {
            q_ref: &f.q,
            q: &m.q,
            qdot_ref: &f.qdot,
            qdot: &m.qdot,
            eef_ref,
            eef,
            contact_ref: &f.contact,
            contact: &m.foot_contact,
        };
        let targets = Targets { vel: [f.base_vel[0], 0.0, 0.0], height: f.base_height };
        self.reward.evaluate(m, &targets, Some(&inputs), terms)
    }

    pub(crate) fn reward_mut(&mut self) -> &mut TaskReward {
        &mut self.reward
    }

    pub(crate) fn reference_start(&mut self, rng: &mut ChaCha8Rng) -> RobotState {
        let frames = self.reference.frames();
        let f = &frames[rng.random_range(0..frames.len())];
        self.start_time_s = f.phase * self.reference.period_s();
        reference_state(f)
    }
}

impl Task for Trot {
    fn name(&self) -> &str {
        "trot"
    }

    fn term_names(&self) -> &[Arc<str>] {
        self.reward.names()
    }

    fn max_reward(&self) -> f64 {
        self.reward.max_total()
    }

    fn start_time_s(&self) -> f64 {
        self.start_time_s
    }

    fn phase_period_s(&self) -> Option<f64> {
        Some(self.reference.period_s())
    }

    fn set_regularisation_scale(&mut self, scale: f64) {
        self.reward.set_regularisation_scale(scale);
    }

    fn initial_state(&mut self, rng: &mut ChaCha8Rng, _ctx: &ResetContext<'_>) -> RobotState {
        self.reference_start(rng)
    }

    fn evaluate(&mut self, m: &Measurement, terms: &mut [f64]) -> Outcome {
        let reward = self.evaluate_reward(m, terms);
        Outcome { reward, terminated: locomotion_terminated(m) }
    }
}
