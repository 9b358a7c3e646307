//! `check_env`: tests the invariants of the `Env` trait on any env, after
//! gymnasium's `check_env`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{BoxSpace, Catalogue, Env, EnvError, Step};

/// Random-action steps taken, across episodes.
const ROLLOUT_STEPS: usize = 300;
/// An episode is cut here if the env never ends one, so that resets
/// mid-stream get exercised too.
const MAX_EPISODE_STEPS: usize = 100;
/// Steps replayed to test that a seed fixes the whole trajectory.
const REPLAY_STEPS: usize = 50;
/// Other seeds tried before concluding that reset ignores the seed.
const OTHER_SEEDS: u64 = 4;

/// Fails with a description of the first broken invariant:
///
/// - observations have the observation space's length, lie in it and are
///   finite; the spaces have at least one dimension;
/// - rewards and reward terms are finite, joint positions too; a step
///   flagged `unstable` ends the episode;
/// - random actions from the action space are accepted for a few hundred
///   steps across several episodes;
/// - `reset(Some(seed))` twice gives the same observation, and the same
///   actions then give the same steps;
/// - if resets are stochastic (`reset(None)` moves the start), a different
///   seed gives a different first observation.
///
/// Leaves `env` in the middle of an episode.
pub fn check_env<E: Env + ?Sized>(env: &mut E, seed: u64) -> Result<(), EnvError> {
    if env.observation_space().dim() == 0 || env.action_space().dim() == 0 {
        return Err(fail(format!(
            "observation space has {} dimensions, action space {}; both need at least 1",
            env.observation_space().dim(),
            env.action_space().dim()
        )));
    }
    check_resets(env, seed)?;
    check_rollout(env, seed)?;
    check_replay(env, seed)
}

/// Fails when an env's layout does not cover its observation vector.
pub fn check_catalogue<E: Env + Catalogue + ?Sized>(env: &E) -> Result<(), EnvError> {
    let (layout_dim, obs_dim) = (env.layout().dim(), env.observation_space().dim());
    if layout_dim != obs_dim {
        return Err(EnvError::LayoutMismatch { layout_dim, obs_dim });
    }
    Ok(())
}

fn check_resets<E: Env + ?Sized>(env: &mut E, seed: u64) -> Result<(), EnvError> {
    let first = env.reset(Some(seed));
    check_obs(env.observation_space(), &first, "reset")?;
    let again = env.reset(Some(seed));
    if again != first {
        return Err(fail(format!("reset(Some({seed})) gave {first:?}, then {again:?}")));
    }
    let next = env.reset(None);
    check_obs(env.observation_space(), &next, "reset(None)")?;
    // A deterministic start has nothing for the seed to change.
    let stochastic = next != first;
    let others = (1..=OTHER_SEEDS).map(|i| seed.wrapping_add(i));
    if stochastic && others.clone().all(|s| env.reset(Some(s)) == first) {
        return Err(fail(format!(
            "reset is stochastic but seeds {seed}..={} all give {first:?}",
            seed.wrapping_add(OTHER_SEEDS)
        )));
    }
    Ok(())
}

fn check_rollout<E: Env + ?Sized>(env: &mut E, seed: u64) -> Result<(), EnvError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    env.reset(Some(seed));
    let mut in_episode = 0;
    for t in 0..ROLLOUT_STEPS {
        let action = env.action_space().sample(&mut rng);
        let step = env.step(&action);
        check_step(env.observation_space(), &step, t)?;
        in_episode += 1;
        if step.terminated || step.truncated || in_episode == MAX_EPISODE_STEPS {
            let obs = env.reset(None);
            check_obs(env.observation_space(), &obs, &format!("reset after step {t}"))?;
            in_episode = 0;
        }
    }
    Ok(())
}

fn check_replay<E: Env + ?Sized>(env: &mut E, seed: u64) -> Result<(), EnvError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15);
    let actions: Vec<_> = (0..REPLAY_STEPS).map(|_| env.action_space().sample(&mut rng)).collect();
    let run = |env: &mut E| -> Vec<Step> {
        env.reset(Some(seed));
        let mut steps = Vec::new();
        for a in &actions {
            let step = env.step(a);
            let done = step.terminated || step.truncated;
            steps.push(step);
            if done {
                break;
            }
        }
        steps
    };
    let (a, b) = (run(env), run(env));
    if let Some(t) = (0..a.len().max(b.len())).find(|&t| a.get(t) != b.get(t)) {
        return Err(fail(format!(
            "same seed {seed} and actions, different step {t}: {:?} vs {:?}",
            a.get(t),
            b.get(t)
        )));
    }
    Ok(())
}

fn check_step(space: &BoxSpace, step: &Step, t: usize) -> Result<(), EnvError> {
    let at = format!("step {t}");
    check_obs(space, &step.obs, &at)?;
    if !step.reward.is_finite() {
        return Err(fail(format!("{at}: reward {}", step.reward)));
    }
    if let Some((name, v)) = step.info.reward_terms.iter().find(|(_, v)| !v.is_finite()) {
        return Err(fail(format!("{at}: reward term `{name}` = {v}")));
    }
    if let Some(v) = step.info.joint_pos_action_units.iter().find(|v| !v.is_finite()) {
        return Err(fail(format!("{at}: joint position {v}")));
    }
    if step.info.unstable && !(step.terminated || step.truncated) {
        return Err(fail(format!("{at}: unstable but the episode goes on")));
    }
    Ok(())
}

fn check_obs(space: &BoxSpace, obs: &[f32], at: &str) -> Result<(), EnvError> {
    if obs.len() != space.dim() {
        return Err(fail(format!("{at}: observation has {} values, the space {}", obs.len(), space.dim())));
    }
    if let Some(i) = (0..obs.len()).find(|&i| !obs[i].is_finite()) {
        return Err(fail(format!("{at}: observation[{i}] = {}", obs[i])));
    }
    if let Some(i) = (0..obs.len()).find(|&i| !(space.low()[i] <= obs[i] && obs[i] <= space.high()[i])) {
        return Err(fail(format!(
            "{at}: observation[{i}] = {} outside [{}, {}]",
            obs[i],
            space.low()[i],
            space.high()[i]
        )));
    }
    Ok(())
}

fn fail(msg: String) -> EnvError {
    EnvError::Check(msg)
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::*;
    use crate::testing::Toy;
    use crate::{ObsLayout, Pendulum};

    /// `Toy` with a fault injected into its resets or steps.
    struct Faulty {
        inner: Toy,
        seed_map: fn(Option<u64>) -> Option<u64>,
        /// Gets the number of steps since construction (not since reset).
        step_map: fn(usize, &mut Step),
        steps: usize,
    }

    impl Faulty {
        fn steps(step_map: fn(usize, &mut Step)) -> Self {
            Self { inner: Toy::new(None), seed_map: |s| s, step_map, steps: 0 }
        }
    }

    impl Env for Faulty {
        fn observation_space(&self) -> &BoxSpace {
            self.inner.observation_space()
        }

        fn action_space(&self) -> &BoxSpace {
            self.inner.action_space()
        }

        fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
            self.inner.reset((self.seed_map)(seed))
        }

        fn step(&mut self, action: &[f32]) -> Step {
            // Only actions from the space reach the env.
            assert!(self.inner.action_space().contains(action));
            let mut step = self.inner.step(action);
            self.steps += 1;
            (self.step_map)(self.steps, &mut step);
            step
        }
    }

    fn message(env: &mut impl Env) -> String {
        match check_env(env, 0) {
            Err(EnvError::Check(msg)) => msg,
            other => panic!("expected a check failure, got {other:?}"),
        }
    }

    #[test]
    fn sound_envs_pass() {
        check_env(&mut Toy::new(Some(30)), 0).unwrap();
        check_env(&mut Pendulum::v1(), 1).unwrap();
        check_env(&mut Box::new(Pendulum::new()) as &mut dyn Env, 2).unwrap();
        check_catalogue(&Pendulum::v1()).unwrap();
    }

    #[test]
    fn takes_random_actions_across_episodes() {
        static STEPS: AtomicUsize = AtomicUsize::new(0);
        static TERMINALS: AtomicUsize = AtomicUsize::new(0);
        let mut env = Faulty::steps(|_, s| {
            STEPS.fetch_add(1, Ordering::Relaxed);
            TERMINALS.fetch_add(usize::from(s.terminated), Ordering::Relaxed);
        });
        env.inner = Toy::new(Some(40));
        check_env(&mut env, 0).unwrap();
        assert!(STEPS.load(Ordering::Relaxed) >= ROLLOUT_STEPS);
        assert!(TERMINALS.load(Ordering::Relaxed) >= 5);
    }

    #[test]
    fn out_of_space_observation_fails() {
        let msg = message(&mut Faulty::steps(|n, s| {
            if n == 7 {
                s.obs[1] = 1.5
            }
        }));
        assert!(msg.contains("step 6: observation[1] = 1.5 outside [-1, 1]"), "{msg}");
    }

    #[test]
    fn wrong_length_and_non_finite_values_fail() {
        assert!(message(&mut Faulty::steps(|_, s| s.obs.push(0.0))).contains("4 values, the space 3"));
        assert!(
            message(&mut Faulty::steps(|n, s| if n == 3 {
                s.obs[0] = f32::NAN
            }))
            .contains("= NaN")
        );
        assert!(
            message(&mut Faulty::steps(|n, s| if n == 9 {
                s.reward = f64::INFINITY
            }))
            .contains("reward inf")
        );
        let msg = message(&mut Faulty::steps(|_, s| s.info.reward_terms[0].1 = f64::NAN));
        assert!(msg.contains("reward term `pos` = NaN"), "{msg}");
    }

    #[test]
    fn unstable_without_ending_fails() {
        let msg = message(&mut Faulty::steps(|n, s| s.info.unstable = n == 2));
        assert!(msg.contains("unstable"), "{msg}");
    }

    #[test]
    fn unseeded_reset_fails() {
        let mut env = Faulty::steps(|_, _| {});
        env.seed_map = |_| None;
        assert!(message(&mut env).contains("reset(Some(0)) gave"));
    }

    #[test]
    fn stochastic_reset_ignoring_the_seed_fails() {
        let mut env = Faulty::steps(|_, _| {});
        env.seed_map = |s| s.map(|_| 7);
        assert!(message(&mut env).contains("seeds 0..=4 all give"));
    }

    #[test]
    fn dynamics_not_fixed_by_the_seed_fail() {
        // The reward drifts with the lifetime step count, unlike a seeded env.
        let msg = message(&mut Faulty::steps(|n, s| s.reward += n as f64 * 1e-3));
        assert!(msg.contains("same seed 0 and actions, different step 0"), "{msg}");
    }

    #[test]
    fn empty_spaces_fail() {
        struct Empty(BoxSpace);
        impl Env for Empty {
            fn observation_space(&self) -> &BoxSpace {
                &self.0
            }
            fn action_space(&self) -> &BoxSpace {
                &self.0
            }
            fn reset(&mut self, _: Option<u64>) -> Vec<f32> {
                Vec::new()
            }
            fn step(&mut self, _: &[f32]) -> Step {
                Step::default()
            }
        }
        assert!(message(&mut Empty(BoxSpace::uniform(0, 0.0, 1.0).unwrap())).contains("at least 1"));
    }

    #[test]
    fn layout_mismatch_fails() {
        struct Short(Toy, ObsLayout);
        impl Env for Short {
            fn observation_space(&self) -> &BoxSpace {
                self.0.observation_space()
            }
            fn action_space(&self) -> &BoxSpace {
                self.0.action_space()
            }
            fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
                self.0.reset(seed)
            }
            fn step(&mut self, action: &[f32]) -> Step {
                self.0.step(action)
            }
        }
        impl Catalogue for Short {
            fn layout(&self) -> &ObsLayout {
                &self.1
            }
        }
        let env = Short(Toy::new(None), ObsLayout::from_pairs(&[("pos", 1)]).unwrap());
        assert_eq!(check_catalogue(&env), Err(EnvError::LayoutMismatch { layout_dim: 1, obs_dim: 3 }));
    }
}
