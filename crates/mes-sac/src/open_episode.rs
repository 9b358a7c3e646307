//! The training episode an epoch ends in the middle of (`EpochEnd::Continue`).
//!
//! A checkpoint holds no simulator state, so it keeps what rebuilds one: the
//! episode's reset seed, the curriculum epoch of its reset, every env action
//! since and where each later epoch began. A resume replays them into a
//! fresh env (envs are deterministic given seed and actions) and checks the
//! last observation bit for bit.

use mes_env::Env;
use serde::{Deserialize, Serialize};

/// One episode in progress, as a checkpoint stores it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct OpenEpisode {
    /// The reset seed.
    pub seed: u64,
    /// The epoch whose `begin_epoch` preceded the reset.
    pub start_epoch: usize,
    /// Env actions (scaled to the env's box), `act_dim` per step.
    pub actions: Vec<f32>,
    /// `(steps taken, epoch)` of each `begin_epoch` after the reset: the
    /// quadruped's pushes and regularisation change mid-episode there.
    pub epochs: Vec<(usize, usize)>,
    /// The return collected so far.
    pub ep_return: f64,
    /// The observation the next action is chosen on.
    pub obs: Vec<f32>,
}

impl OpenEpisode {
    pub fn new(seed: u64, start_epoch: usize) -> Self {
        Self { seed, start_epoch, ..Self::default() }
    }

    pub fn steps(&self, act_dim: usize) -> usize {
        self.actions.len() / act_dim.max(1)
    }

    /// Rebuilds the episode's state in `env` by replaying it; `Err` says why
    /// the replay does not land where the checkpoint was written.
    pub fn replay_into(&self, env: &mut dyn Env) -> Result<(), String> {
        let act_dim = env.action_space().dim();
        if act_dim == 0 || !self.actions.len().is_multiple_of(act_dim) {
            return Err(format!("{} stored actions are not whole steps of {act_dim}", self.actions.len()));
        }
        env.begin_epoch(self.start_epoch);
        let mut obs = env.reset(Some(self.seed));
        let mut boundaries = self.epochs.iter().peekable();
        for (i, a) in self.actions.chunks_exact(act_dim).enumerate() {
            while let Some(&(_, epoch)) = boundaries.next_if(|(at, _)| *at == i) {
                env.begin_epoch(epoch);
            }
            let st = env.step(a);
            if st.terminated || st.truncated {
                return Err(format!("the replayed episode ended at step {} of {}", i + 1, self.steps(act_dim)));
            }
            obs = st.obs;
        }
        // Boundaries after the last action: begin_epoch of the epoch to come
        // is the caller's (run_epoch calls it).
        let same = obs.len() == self.obs.len() && obs.iter().zip(&self.obs).all(|(a, b)| a.to_bits() == b.to_bits());
        if !same {
            return Err(format!(
                "after {} replayed steps the observation differs from the one stored",
                self.steps(act_dim)
            ));
        }
        Ok(())
    }
}
