//! What both robots' envs keep of the running episode to answer
//! `Env::step` the same way: the step count and time limit, the named
//! reward terms, and the last observation that an unstable step repeats.

use std::sync::Arc;

use mes_env::{Info, Step};

/// One episode's bookkeeping: an env fills `terms` and counts `steps`; this
/// turns them into [`Step`]s.
#[derive(Clone, Debug)]
pub(crate) struct Episode {
    /// The episode ended unstable: every step until the next reset is terminal.
    pub dead: bool,
    /// Policy steps since the reset.
    pub steps: usize,
    /// Steps after which a step is truncated.
    pub max_steps: usize,
    /// The last step's weighted reward terms, in the reward's order.
    pub terms: Vec<f64>,
    last_obs: Vec<f32>,
}

impl Episode {
    pub(crate) fn new(max_steps: usize, terms: usize, obs_dim: usize) -> Self {
        Self { dead: false, steps: 0, max_steps, terms: vec![0.0; terms], last_obs: vec![0.0; obs_dim] }
    }

    /// A step of `action` is refused: the episode is over, or the action is not finite.
    pub(crate) fn refuses(&self, action: &[f32]) -> bool {
        self.dead || action.iter().any(|a| !a.is_finite())
    }

    /// Keeps `obs` as the last observation and hands it on.
    pub(crate) fn observed(&mut self, obs: Vec<f32>) -> Vec<f32> {
        self.last_obs.clone_from(&obs);
        obs
    }

    /// Ends the episode unstable: the last observation again, no reward,
    /// every term 0, terminated.
    pub(crate) fn unstable(&mut self, names: &[Arc<str>]) -> Step {
        self.dead = true;
        self.terms.fill(0.0);
        let info = Info { unstable: true, reward_terms: self.named_terms(names), ..Info::default() };
        Step { obs: self.last_obs.clone(), reward: 0.0, terminated: true, truncated: false, info }
    }

    /// A finished step: truncated at `max_steps` unless it terminated;
    /// `q_t` is the measured state in action units that the action was
    /// chosen on (eq. 5).
    pub(crate) fn step(&self, obs: Vec<f32>, reward: f64, terminated: bool, names: &[Arc<str>], q_t: Vec<f32>) -> Step {
        Step {
            obs,
            reward,
            terminated,
            truncated: !terminated && self.steps >= self.max_steps,
            info: Info { reward_terms: self.named_terms(names), joint_pos_action_units: q_t, unstable: false },
        }
    }

    fn named_terms(&self, names: &[Arc<str>]) -> Vec<(Arc<str>, f64)> {
        names.iter().cloned().zip(self.terms.iter().copied()).collect()
    }
}
