//! `[warm_start]` of a run config: demonstrations from a scripted controller
//! fill the replay buffer and the actor is cloned from them before SAC's
//! first update (beyond the paper, which learns every expert from scratch;
//! see docs/RESULTS.md for what it buys on 2 cores).
//!
//! DAgger-style: the env executes the controller's action plus Gaussian
//! noise (so the demonstrations visit states off the controller's own
//! path), and the clone learns the controller's clean action in each of
//! those states. The executed transitions go into the replay buffer, so the
//! critics see the demonstrations' rewards from the first update.

use crate::error::{Context, Result, bail};
use mes_env::{Env, RandomInputs, SelectObs};
use mes_nn::seeded_rng;
use mes_sac::{CloneConfig, Trainer};
use mes_sim::{BaselineTrot, QuadrupedEnv, TrotConfig};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::run_config::RunConfig;

/// The scripted controllers that can demonstrate.
pub const CONTROLLERS: [&str; 1] = ["baseline_trot"];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmStart {
    /// Which controller demonstrates: `baseline_trot` ([`BaselineTrot`] with
    /// its default gait).
    pub controller: String,
    /// Demonstration episodes (each as long as the run's env episodes).
    pub episodes: usize,
    /// Standard deviation of the noise on the executed actions, in action
    /// units ([-1, 1]); each episode draws its own level uniformly in
    /// [0, action_noise]. Typical 0.05-0.1.
    pub action_noise: f64,
    /// Cloning settings; absent: demonstrations only fill the replay buffer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clone: Option<CloneConfig>,
}

impl WarmStart {
    pub fn validate(&self, config: &RunConfig) -> Result<()> {
        if !CONTROLLERS.contains(&self.controller.as_str()) {
            bail!(
                "field `warm_start.controller` = {:?}: unknown controller; known: {}",
                self.controller,
                CONTROLLERS.join(", ")
            );
        }
        if self.episodes == 0 || self.episodes > 10_000 {
            bail!("field `warm_start.episodes` = {}: must be in [1, 10000]", self.episodes);
        }
        if !(self.action_noise.is_finite() && (0.0..=1.0).contains(&self.action_noise)) {
            bail!("field `warm_start.action_noise` = {}: must be in [0, 1]", self.action_noise);
        }
        if config.env.name != "quadruped" {
            bail!("field `warm_start`: the controllers drive the quadruped env, not {:?}", config.env.name);
        }
        if let Some(c) = &self.clone {
            c.validate()?;
        }
        Ok(())
    }
}

/// What a warm start did, written to `OUT/warm_start.json`.
#[derive(Debug, Serialize)]
pub struct WarmStartReport {
    pub transitions: usize,
    pub episodes: usize,
    /// Mean return of the (noisy) demonstration episodes.
    pub demo_return_mean: f64,
    /// Episodes that ended early (falls).
    pub demo_falls: usize,
    /// Mean squared action error of each cloning epoch.
    pub clone_losses: Vec<f64>,
}

/// Runs the demonstrations into `trainer`'s replay buffer and, when `clone`
/// is set and `clone_actor` asks for it, clones the actor from them. The
/// demonstration env is the run's own (random inputs and selection
/// included); the controller reads the quadruped inside it.
pub fn warm_start(
    config: &RunConfig,
    ws: &WarmStart,
    trainer: &mut Trainer,
    clone_actor: bool,
) -> Result<WarmStartReport> {
    let quad = config.env.quadruped()?;
    let k = config.env.random_inputs;
    match (&config.env.select, k) {
        (None, 0) => demonstrate(config, ws, trainer, clone_actor, quad, |e| e),
        (None, _) => demonstrate(config, ws, trainer, clone_actor, RandomInputs::new(quad, k)?, |e| e.inner()),
        (Some(vars), 0) => demonstrate(config, ws, trainer, clone_actor, SelectObs::new(quad, vars)?, |e| e.inner()),
        (Some(vars), _) => {
            let env = SelectObs::new(RandomInputs::new(quad, k)?, vars)?;
            demonstrate(config, ws, trainer, clone_actor, env, |e| e.inner().inner())
        }
    }
}

fn demonstrate<E: Env>(
    config: &RunConfig,
    ws: &WarmStart,
    trainer: &mut Trainer,
    clone_actor: bool,
    mut env: E,
    quad: fn(&E) -> &QuadrupedEnv,
) -> Result<WarmStartReport> {
    env.begin_epoch(0);
    let mut controller = BaselineTrot::new(quad(&env).model(), TrotConfig::default())?;
    // Streams apart from training's and evaluation's episode seeds.
    let mut rng = seeded_rng(config.train.seed ^ 0x5741_524D_5354_4152);
    let (mut obs_rows, mut labels) = (Vec::new(), Vec::new());
    let (mut returns, mut falls) = (0.0, 0);
    for episode in 0..ws.episodes {
        let noise = ws.action_noise * rng.random_range(0.0..=1.0);
        let mut obs = env.reset(Some(rng.random()));
        controller.reset();
        loop {
            let label = controller.act(quad(&env));
            let executed: Vec<f32> = label
                .iter()
                .map(|a| {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    (*a as f64 + noise * e).clamp(-1.0, 1.0) as f32
                })
                .collect();
            let st = env.step(&executed);
            let terminated = st.terminated || st.info.unstable;
            trainer
                .push_transition(&obs, &executed, st.reward, &st.obs, terminated, &st.info.joint_pos_action_units)
                .with_context(|| format!("demonstration episode {episode}"))?;
            obs_rows.extend_from_slice(&obs);
            labels.extend_from_slice(&label);
            returns += st.reward;
            if terminated {
                falls += 1;
            }
            if terminated || st.truncated {
                break;
            }
            obs = st.obs;
        }
    }
    let transitions = labels.len() / env.action_space().dim();
    let clone_losses = match (&ws.clone, clone_actor) {
        (Some(c), true) => trainer.sac_mut().behaviour_clone(&obs_rows, &labels, c, &mut rng)?,
        _ => Vec::new(),
    };
    Ok(WarmStartReport {
        transitions,
        episodes: ws.episodes,
        demo_return_mean: returns / ws.episodes as f64,
        demo_falls: falls,
        clone_losses,
    })
}
