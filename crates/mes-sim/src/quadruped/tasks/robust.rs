//! Robust locomotion, the multi-expert task of section 5.4.1: the
//! gait-recovery reward while fallen, the locomotion reward otherwise.

use std::path::Path;
use std::sync::Arc;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::gait_recovery::GaitRecovery;
use super::rsi::{Fallen, fallen_state, standing_state};
use super::trot::Trot;
use crate::error::SimError;
use crate::quadruped::reference::Reference;
use crate::quadruped::task::{Measurement, Outcome, ResetContext, Task};
use crate::quadruped::world::RobotState;

/// Fallen: base below this height, m (section 5.4.1: 0.4).
pub const FALLEN_HEIGHT: f64 = 0.4;
/// Fallen: roll or pitch beyond this, rad (section 5.4.1: 20 degrees).
pub const FALLEN_TILT: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// Whether the robust task treats `m` as fallen (gait-recovery reward).
pub fn is_fallen(m: &Measurement) -> bool {
    m.base_pos[2] < FALLEN_HEIGHT || m.roll_pitch.iter().any(|a| a.abs() > FALLEN_TILT)
}

/// Where robust-locomotion episodes start (`task.starts` in TOML).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RobustStarts {
    /// Training RSI: half the episodes from a trot reference frame, half
    /// fallen in the gait-recovery mix (prone 40%, supine 40%, a side 20%).
    #[default]
    Training,
    /// The robustness suite (section 5.5): a quarter each prone, supine, on
    /// a side, and standing at rest in the nominal stance.
    Evaluation,
}

/// Terms: every gait-recovery term, then every locomotion term; the
/// inactive reward's terms are 0. Each reward is divided by its maximum and
/// the recovery one also scaled by `recovery_scale` (this project's choice;
/// the paper does not say): unscaled, r_gr (max 19) pays up to 4x a perfect
/// r_loco step (max 4.3), so crouching just below 0.4 m would beat
/// trotting. The step reward is thus in [0, 1]. RSI: prone poses or
/// reference frames, even odds ([`RobustStarts`]). Terminates when two
/// legs collide.
#[derive(Clone, Debug)]
pub struct RobustLocomotion {
    recovery: GaitRecovery,
    trot: Trot,
    names: Vec<Arc<str>>,
    split: usize,
    start_time_s: f64,
    recovery_scale: f64,
    starts: RobustStarts,
}

impl RobustLocomotion {
    /// `recovery_scale` in (0, 1]: the most a fallen step earns, relative to
    /// a perfect locomotion step (0.5 by default in [`super::TaskConfig`]).
    pub fn new(
        recovery_reward: &Path,
        locomotion_reward: &Path,
        reference: Arc<Reference>,
        recovery_scale: f64,
    ) -> Result<Self, SimError> {
        if !(recovery_scale.is_finite() && recovery_scale > 0.0 && recovery_scale <= 1.0) {
            return Err(SimError::config("task.recovery_scale", recovery_scale, "must be in (0, 1]"));
        }
        let recovery = GaitRecovery::new(recovery_reward)?;
        let trot = Trot::new(locomotion_reward, reference)?;
        let names: Vec<Arc<str>> = recovery.term_names().iter().chain(trot.term_names()).cloned().collect();
        let split = recovery.term_names().len();
        Ok(Self { recovery, trot, names, split, start_time_s: 0.0, recovery_scale, starts: RobustStarts::Training })
    }

    /// Starts episodes as `starts` says.
    pub fn with_starts(mut self, starts: RobustStarts) -> Self {
        self.starts = starts;
        self
    }
}

impl Task for RobustLocomotion {
    fn name(&self) -> &str {
        "robust_locomotion"
    }

    fn term_names(&self) -> &[Arc<str>] {
        &self.names
    }

    fn max_reward(&self) -> f64 {
        1.0
    }

    fn start_time_s(&self) -> f64 {
        self.start_time_s
    }

    fn phase_period_s(&self) -> Option<f64> {
        self.trot.phase_period_s()
    }

    fn set_regularisation_scale(&mut self, scale: f64) {
        self.recovery.set_regularisation_scale(scale);
        self.trot.reward_mut().set_regularisation_scale(scale);
    }

    fn initial_state(&mut self, rng: &mut ChaCha8Rng, ctx: &ResetContext<'_>) -> RobotState {
        // The recovery reward's height target, needed whichever start is drawn.
        self.recovery.prepare(ctx);
        self.start_time_s = 0.0;
        match self.starts {
            RobustStarts::Training if rng.random_bool(0.5) => {
                let s = self.trot.reference_start(rng);
                self.start_time_s = self.trot.start_time_s();
                s
            }
            RobustStarts::Training => {
                let pose = Fallen::draw(rng);
                fallen_state(rng, ctx, pose)
            }
            RobustStarts::Evaluation => {
                let pose = match rng.random_range(0..4u8) {
                    0 => Fallen::Prone,
                    1 => Fallen::Supine,
                    2 => Fallen::Side { left: rng.random_bool(0.5) },
                    _ => return standing_state(ctx),
                };
                fallen_state(rng, ctx, pose)
            }
        }
    }

    fn evaluate(&mut self, m: &Measurement, terms: &mut [f64]) -> Outcome {
        terms.fill(0.0);
        let (recovery, loco) = terms.split_at_mut(self.split);
        let (terms, scale, reward) = if is_fallen(m) {
            let scale = self.recovery_scale / self.recovery.max_reward();
            let reward = self.recovery.evaluate(m, recovery).reward;
            (recovery, scale, reward)
        } else {
            let scale = 1.0 / self.trot.max_reward();
            let reward = self.trot.evaluate_reward(m, loco);
            (loco, scale, reward)
        };
        terms.iter_mut().for_each(|t| *t *= scale);
        let reward = reward * scale;
        // Legs tangled in each other only: a thigh brushing the base box is
        // what rolling over does with this model's coarse shapes (ANYmal's
        // hip offsets keep its thighs clear), and ending on it ended almost
        // every get-up attempt within a few steps.
        Outcome { reward, terminated: m.contacts.legs_collide }
    }
}
