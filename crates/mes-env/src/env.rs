//! The environment interface, after gymnasium's `Env`.

use std::sync::Arc;

use crate::BoxSpace;

/// What one step returns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Step {
    pub obs: Vec<f32>,
    pub reward: f64,
    /// The episode reached a terminal state (fall, goal): no bootstrapping.
    pub terminated: bool,
    /// The episode was cut short (time limit): the value still bootstraps
    /// from `obs`, unlike `terminated`.
    pub truncated: bool,
    pub info: Info,
}

/// Side information of a step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Info {
    /// The named terms of the reward (eq. 10), weighted, in a fixed order
    /// per env, so training logs can show each one.
    pub reward_terms: Vec<(Arc<str>, f64)>,
    /// Measured joint positions in action units at the state the action was
    /// chosen in (`q_t` of `s_t`, not of the step's result), for SAC's
    /// smoothness loss `||mu(s_t) - q_t||` (eq. 5); empty when the env has none.
    pub joint_pos_action_units: Vec<f32>,
    /// The simulation became non-finite or exploded; the episode is over.
    pub unstable: bool,
}

/// A gymnasium-like environment with box observation and action spaces.
///
/// Invariants an implementation keeps (see `check_env`): observations lie
/// in `observation_space` and are finite; `step` accepts any action in
/// `action_space`; `reset(Some(seed))` twice gives the same observation.
pub trait Env: Send {
    fn observation_space(&self) -> &BoxSpace;
    fn action_space(&self) -> &BoxSpace;
    /// Starts an episode. `Some(seed)` reseeds the env's generator, `None`
    /// continues its stream.
    fn reset(&mut self, seed: Option<u64>) -> Vec<f32>;
    /// Applies `action` (length `action_space().dim()`).
    fn step(&mut self, action: &[f32]) -> Step;
    /// A trainer starts epoch `epoch` (0-based; also after a resume):
    /// curricula (section 3.2.4) change difficulty here. Wrappers forward it.
    fn begin_epoch(&mut self, _epoch: usize) {}
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn observation_space(&self) -> &BoxSpace {
        (**self).observation_space()
    }

    fn action_space(&self) -> &BoxSpace {
        (**self).action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        (**self).reset(seed)
    }

    fn step(&mut self, action: &[f32]) -> Step {
        (**self).step(action)
    }

    fn begin_epoch(&mut self, epoch: usize) {
        (**self).begin_epoch(epoch)
    }
}
