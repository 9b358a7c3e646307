//! `VecEnv`: several copies of an env stepped in parallel.

use rayon::prelude::*;

use crate::{BoxSpace, Catalogue, Env, EnvError, ObsLayout, Step};

/// Envs with equal spaces, stepped in parallel on rayon's pool.
///
/// No auto-reset: the caller resets finished envs with
/// [`VecEnv::reset_one`], so it sees every final observation.
#[derive(Clone, Debug)]
pub struct VecEnv<E> {
    envs: Vec<E>,
}

impl<E: Env> VecEnv<E> {
    /// Fails on an empty list or envs whose spaces differ from the first's.
    pub fn new(envs: Vec<E>) -> Result<Self, EnvError> {
        let Some(first) = envs.first() else {
            return Err(EnvError::Config { field: "envs", value: "[]".into(), reason: "needs at least one env" });
        };
        if let Some(i) = envs.iter().position(|e| {
            e.observation_space() != first.observation_space() || e.action_space() != first.action_space()
        }) {
            return Err(EnvError::Space(format!("env {i}'s spaces differ from env 0's")));
        }
        Ok(Self { envs })
    }

    /// `n` envs made by `make(i)`.
    pub fn from_fn(n: usize, make: impl FnMut(usize) -> E) -> Result<Self, EnvError> {
        Self::new((0..n).map(make).collect())
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a `VecEnv` holds at least one env.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Each env's observation space.
    pub fn observation_space(&self) -> &BoxSpace {
        self.envs[0].observation_space()
    }

    /// Each env's action space.
    pub fn action_space(&self) -> &BoxSpace {
        self.envs[0].action_space()
    }

    /// The envs, in order.
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// The envs, mutably; replacing one with different spaces breaks the
    /// `VecEnv`'s invariant.
    pub fn envs_mut(&mut self) -> &mut [E] {
        &mut self.envs
    }

    /// Resets every env, env `i` with `seed + i` (wrapping); `None`
    /// continues each env's own stream.
    pub fn reset_all(&mut self, seed: Option<u64>) -> Vec<Vec<f32>> {
        self.envs.par_iter_mut().enumerate().map(|(i, e)| e.reset(seed.map(|s| s.wrapping_add(i as u64)))).collect()
    }

    /// Resets env `i` alone.
    ///
    /// # Panics
    ///
    /// If `i >= len()`.
    pub fn reset_one(&mut self, i: usize, seed: Option<u64>) -> Vec<f32> {
        self.envs[i].reset(seed)
    }

    /// Steps env `i` with `actions[i]`, all in parallel; results in env order.
    ///
    /// # Panics
    ///
    /// If `actions.len() != len()`, or where an env's `step` panics.
    pub fn step_all(&mut self, actions: &[Vec<f32>]) -> Vec<Step> {
        assert_eq!(actions.len(), self.envs.len(), "{} actions for {} envs", actions.len(), self.envs.len());
        self.envs.par_iter_mut().zip(actions).map(|(e, a)| e.step(a)).collect()
    }
}

impl<E: Catalogue> Catalogue for VecEnv<E> {
    /// Env 0's layout.
    fn layout(&self) -> &ObsLayout {
        self.envs[0].layout()
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::testing::Toy;
    use crate::{Pendulum, RandomInputs, TimeLimit};

    #[test]
    fn equals_stepping_one_by_one() {
        let make = |_| RandomInputs::new(Pendulum::v1(), 2).unwrap();
        let mut vec = VecEnv::from_fn(5, make).unwrap();
        let mut singles: Vec<_> = (0..5).map(make).collect();
        let obs = vec.reset_all(Some(100));
        let single_obs: Vec<_> = singles.iter_mut().enumerate().map(|(i, e)| e.reset(Some(100 + i as u64))).collect();
        assert_eq!(obs, single_obs);
        // Different seeds: the envs are not copies of each other.
        assert_ne!(obs[0], obs[1]);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        for _ in 0..250 {
            let actions: Vec<_> = (0..5).map(|_| vec.action_space().sample(&mut rng)).collect();
            let steps = vec.step_all(&actions);
            let single: Vec<_> = singles.iter_mut().zip(&actions).map(|(e, a)| e.step(a)).collect();
            assert_eq!(steps, single);
            for (i, s) in steps.iter().enumerate().filter(|(_, s)| s.truncated) {
                assert_eq!(vec.reset_one(i, None), singles[i].reset(None));
                assert_eq!(s.obs.len(), 5);
            }
        }
        assert_eq!(vec.layout().dim(), 5);
    }

    #[test]
    fn unseeded_reset_continues_each_stream() {
        let mut vec = VecEnv::from_fn(3, |_| Toy::new(None)).unwrap();
        let first = vec.reset_all(Some(0));
        assert_ne!(vec.reset_all(None), first);
        assert_eq!(vec.reset_all(Some(0)), first);
    }

    #[test]
    fn bad_construction_is_an_error() {
        assert!(matches!(VecEnv::<Toy>::new(Vec::new()), Err(EnvError::Config { field: "envs", .. })));
        let mixed = vec![
            Box::new(Toy::new(None)) as Box<dyn Env>,
            Box::new(TimeLimit::new(Toy::new(None), 5).unwrap()),
            Box::new(Pendulum::new()),
        ];
        assert!(matches!(VecEnv::new(mixed), Err(EnvError::Space(m)) if m.contains("env 2")));
    }

    #[test]
    #[should_panic(expected = "2 actions for 3 envs")]
    fn wrong_action_count_panics() {
        let mut vec = VecEnv::from_fn(3, |_| Toy::new(None)).unwrap();
        vec.step_all(&[vec![0.0], vec![0.0]]);
    }
}
