//! `TimeLimit`: cuts episodes after a fixed number of steps.

use crate::{BoxSpace, Catalogue, Env, EnvError, ObsLayout, Step};

/// Sets `truncated` on the `max_steps`-th step after a reset (and on any
/// later one), after gymnasium's `TimeLimit`.
///
/// Truncation is not termination: `terminated` stays what the inner env
/// said, so a learner still bootstraps from the last observation.
#[derive(Clone, Debug)]
pub struct TimeLimit<E> {
    inner: E,
    max_steps: usize,
    elapsed: usize,
}

impl<E: Env> TimeLimit<E> {
    /// Fails when `max_steps` is 0.
    pub fn new(inner: E, max_steps: usize) -> Result<Self, EnvError> {
        if max_steps == 0 {
            return Err(EnvError::Config { field: "max_steps", value: "0".into(), reason: "must be at least 1" });
        }
        Ok(Self::new_unchecked(inner, max_steps))
    }

    /// For in-crate constants known to be non-zero.
    pub(crate) fn new_unchecked(inner: E, max_steps: usize) -> Self {
        debug_assert!(max_steps > 0);
        Self { inner, max_steps, elapsed: 0 }
    }
}

impl<E> TimeLimit<E> {
    /// Steps after which an episode is truncated.
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }

    /// Steps taken since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed
    }

    /// The wrapped env.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped env, mutably; changing its state mid-episode leaves
    /// the step count alone.
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Unwraps the env.
    pub fn into_inner(self) -> E {
        self.inner
    }
}

impl<E: Env> Env for TimeLimit<E> {
    fn observation_space(&self) -> &BoxSpace {
        self.inner.observation_space()
    }

    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        self.elapsed = 0;
        self.inner.reset(seed)
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let mut step = self.inner.step(action);
        self.elapsed += 1;
        if self.elapsed >= self.max_steps {
            step.truncated = true;
        }
        step
    }

    fn begin_epoch(&mut self, epoch: usize) {
        self.inner.begin_epoch(epoch);
    }
}

impl<E: Catalogue> Catalogue for TimeLimit<E> {
    fn layout(&self) -> &ObsLayout {
        self.inner.layout()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::Toy;

    /// `(terminated, truncated)` of each step of one episode of `n` steps.
    fn flags(env: &mut impl Env, n: usize) -> Vec<(bool, bool)> {
        env.reset(Some(3));
        (0..n).map(|_| env.step(&[0.5])).map(|s| (s.terminated, s.truncated)).collect()
    }

    #[test]
    fn truncates_on_the_last_step_without_terminating() {
        let mut env = TimeLimit::new(Toy::new(None), 4).unwrap();
        assert_eq!(flags(&mut env, 5), [(false, false), (false, false), (false, false), (false, true), (false, true)]);
        assert_eq!(env.elapsed_steps(), 5);
    }

    #[test]
    fn keeps_the_inner_termination() {
        // Terminal before the limit: terminated only.
        let mut early = TimeLimit::new(Toy::new(Some(2)), 4).unwrap();
        assert_eq!(flags(&mut early, 2), [(false, false), (true, false)]);
        // Terminal on the limit's step: both flags, and termination is not lost.
        let mut same = TimeLimit::new(Toy::new(Some(3)), 3).unwrap();
        assert_eq!(flags(&mut same, 3), [(false, false), (false, false), (true, true)]);
    }

    #[test]
    fn reset_restarts_the_count() {
        let mut env = TimeLimit::new(Toy::new(None), 2).unwrap();
        assert_eq!(flags(&mut env, 2), [(false, false), (false, true)]);
        assert_eq!(flags(&mut env, 2), [(false, false), (false, true)]);
    }

    #[test]
    fn passes_observations_and_rewards_through() {
        let mut plain = Toy::new(None);
        let mut wrapped = TimeLimit::new(Toy::new(None), 10).unwrap();
        assert_eq!(plain.reset(Some(9)), wrapped.reset(Some(9)));
        let (a, b) = (plain.step(&[0.3]), wrapped.step(&[0.3]));
        assert_eq!((a.obs, a.reward, a.info), (b.obs, b.reward, b.info));
        assert_eq!(wrapped.layout(), plain.layout());
    }

    #[test]
    fn zero_steps_is_a_config_error() {
        let err = TimeLimit::new(Toy::new(None), 0).unwrap_err();
        assert!(matches!(err, EnvError::Config { field: "max_steps", .. }));
        assert!(err.to_string().contains("`max_steps` = 0"), "{err}");
    }
}
