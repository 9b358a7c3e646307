//! `RandomInputs`: irrelevant state variables for validating state
//! selection (paper, section 5.2).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{BoxSpace, Catalogue, Env, EnvError, ObsLayout, Step};

/// The ChaCha stream of the random inputs, apart from stream 0 that envs
/// seeded with the same number use, so the inputs are independent of them.
const STREAM: u64 = 1;

/// Appends `k` variables `random_0 .. random_{k-1}`, each drawn afresh
/// from U(-1, 1) at every reset and step.
///
/// `reset(Some(seed))` reseeds them from `seed`, so the whole observation
/// is reproducible; before the first seeded reset they use seed 0.
#[derive(Clone, Debug)]
pub struct RandomInputs<E> {
    inner: E,
    k: usize,
    rng: ChaCha8Rng,
    obs_space: BoxSpace,
    layout: ObsLayout,
}

impl<E: Env + Catalogue> RandomInputs<E> {
    /// Fails when the inner layout does not match its observation space or
    /// already has a variable named `random_i`.
    pub fn new(inner: E, k: usize) -> Result<Self, EnvError> {
        let (layout_dim, obs_dim) = (inner.layout().dim(), inner.observation_space().dim());
        if layout_dim != obs_dim {
            return Err(EnvError::LayoutMismatch { layout_dim, obs_dim });
        }
        let layout = inner.layout().concat(&ObsLayout::numbered("random", k)?)?;
        let obs_space = inner.observation_space().concat(&BoxSpace::uniform(k, -1.0, 1.0)?);
        Ok(Self { inner, k, rng: rng_for(0), obs_space, layout })
    }
}

impl<E> RandomInputs<E> {
    /// How many random variables are appended.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The wrapped env.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped env, mutably.
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Unwraps the env.
    pub fn into_inner(self) -> E {
        self.inner
    }

    fn append(&mut self, obs: &mut Vec<f32>) {
        obs.extend((0..self.k).map(|_| self.rng.random_range(-1.0f32..1.0)));
    }
}

fn rng_for(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM);
    rng
}

impl<E: Env> Env for RandomInputs<E> {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = rng_for(seed);
        }
        let mut obs = self.inner.reset(seed);
        self.append(&mut obs);
        obs
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let mut step = self.inner.step(action);
        self.append(&mut step.obs);
        step
    }

    fn begin_epoch(&mut self, epoch: usize) {
        self.inner.begin_epoch(epoch);
    }
}

impl<E> Catalogue for RandomInputs<E> {
    fn layout(&self) -> &ObsLayout {
        &self.layout
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check_env;
    use crate::testing::Toy;

    fn env(k: usize) -> RandomInputs<Toy> {
        RandomInputs::new(Toy::new(None), k).unwrap()
    }

    #[test]
    fn layout_and_space_gain_k_unit_variables() {
        let e = env(3);
        assert_eq!(e.layout().names().collect::<Vec<_>>(), ["pos", "vel", "random_0", "random_1", "random_2"]);
        assert_eq!(e.layout().range("random_2"), Some(5..6));
        assert_eq!(e.observation_space().dim(), 6);
        assert_eq!(e.observation_space().low()[3..], [-1.0; 3]);
        assert_eq!(e.observation_space().high()[3..], [1.0; 3]);
    }

    #[test]
    fn inner_columns_pass_through_and_random_ones_are_fresh_each_step() {
        let (mut plain, mut e) = (Toy::new(None), env(4));
        let first = e.reset(Some(5));
        assert_eq!(first[..3], plain.reset(Some(5))[..]);
        let mut previous = first[3..].to_vec();
        for _ in 0..20 {
            let (a, b) = (plain.step(&[0.2]), e.step(&[0.2]));
            assert_eq!(b.obs[..3], a.obs[..]);
            assert_eq!(b.reward, a.reward);
            assert!(b.obs[3..].iter().all(|v| (-1.0..1.0).contains(v)));
            assert_ne!(b.obs[3..], previous[..]);
            previous = b.obs[3..].to_vec();
        }
    }

    #[test]
    fn seeded_from_the_reset_seed() {
        let (mut a, mut b) = (env(10), env(10));
        assert_eq!(a.reset(Some(7)), b.reset(Some(7)));
        assert_eq!(a.step(&[0.0]).obs, b.step(&[0.0]).obs);
        let other = b.reset(Some(8));
        assert_ne!(a.reset(Some(7))[3..], other[3..]);
        // Unseeded resets continue the stream instead of repeating it.
        assert_ne!(a.reset(None)[3..], a.reset(None)[3..]);
    }

    #[test]
    fn values_cover_the_unit_interval() {
        let mut e = env(10);
        e.reset(Some(1));
        let vals: Vec<f32> = (0..100).flat_map(|_| e.step(&[0.0]).obs.split_off(3)).collect();
        let mean = vals.iter().sum::<f32>() / vals.len() as f32;
        // U(-1, 1): mean 0, standard error of the mean 0.018 for 1000 draws.
        assert!(mean.abs() < 0.1, "{mean}");
        assert!(vals.iter().any(|&v| v < -0.9) && vals.iter().any(|&v| v > 0.9));
    }

    #[test]
    fn name_clash_is_an_error() {
        let err = RandomInputs::new(env(2), 1).unwrap_err();
        assert_eq!(err, EnvError::DuplicateVar { name: "random_0".into() });
    }

    #[test]
    fn passes_check_env() {
        check_env(&mut env(10), 11).unwrap();
    }
}
