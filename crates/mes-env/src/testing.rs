//! A tiny env for the wrappers' tests: a point on [-1, 1] pushed by the
//! action, with a stochastic start and an optional terminal step.

use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{BoxSpace, Catalogue, Env, Info, ObsLayout, Step};

#[derive(Debug, Clone)]
pub(crate) struct Toy {
    rng: ChaCha8Rng,
    pos: f32,
    last_action: f32,
    t: usize,
    /// Terminate on this step of an episode (1-based).
    terminate_at: Option<usize>,
    obs_space: BoxSpace,
    action_space: BoxSpace,
    layout: ObsLayout,
}

impl Toy {
    pub(crate) fn new(terminate_at: Option<usize>) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(0),
            pos: 0.0,
            last_action: 0.0,
            t: 0,
            terminate_at,
            obs_space: BoxSpace::uniform(3, -1.0, 1.0).unwrap(),
            action_space: BoxSpace::uniform(1, -1.0, 1.0).unwrap(),
            layout: ObsLayout::from_pairs(&[("pos", 1), ("vel", 2)]).unwrap(),
        }
    }

    fn obs(&self) -> Vec<f32> {
        vec![self.pos, self.last_action, -self.last_action]
    }
}

impl Env for Toy {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.pos = self.rng.random_range(-1.0..1.0);
        self.last_action = 0.0;
        self.t = 0;
        self.obs()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let a = action[0].clamp(-1.0, 1.0);
        self.pos = (self.pos + 0.1 * a).clamp(-1.0, 1.0);
        self.last_action = a;
        self.t += 1;
        let reward = -f64::from(self.pos * self.pos);
        Step {
            obs: self.obs(),
            reward,
            terminated: self.terminate_at == Some(self.t),
            truncated: false,
            info: Info { reward_terms: vec![(Arc::from("pos"), reward)], ..Info::default() },
        }
    }
}

impl Catalogue for Toy {
    fn layout(&self) -> &ObsLayout {
        &self.layout
    }
}
