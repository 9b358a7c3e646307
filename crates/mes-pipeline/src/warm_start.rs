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
use mes_env::{Catalogue, Env, RandomInputs, SelectObs};
use mes_nn::seeded_rng;
use mes_sac::{CloneConfig, Trainer};
use mes_sim::dual_arm::{DualArmEnv, DualArmTask};
use mes_sim::{BaselineTrot, QuadrupedEnv, TrotConfig};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::run_config::RunConfig;

/// The scripted controllers that can demonstrate, the env each drives and,
/// on the dual arm, the one task it demonstrates.
pub const CONTROLLERS: [(&str, &str, Option<DualArmTask>); 3] = [
    ("baseline_trot", "quadruped", None),
    ("baseline_pusher", "dual_arm", Some(DualArmTask::Pregrasp)),
    ("baseline_grasp", "dual_arm", Some(DualArmTask::Grasp)),
];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarmStart {
    /// Which controller demonstrates: `baseline_trot` ([`BaselineTrot`] with
    /// its default gait) on the quadruped, `baseline_pusher` (the dual-arm
    /// baseline's tilt, `DualArmEnv::scripted_action`) on the pregrasp task,
    /// `baseline_grasp` (its hand after the tilt) on the grasp task.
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
    /// Keep the demonstrations in a buffer of their own and draw each
    /// batch half from it, half from online replay (RLPD's symmetric
    /// sampling, `mes_sac::Trainer::keep_demos`), instead of mixing them
    /// into replay where online data soon outnumbers them. Off by default.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub keep_demos: bool,
}

impl WarmStart {
    pub fn validate(&self, config: &RunConfig) -> Result<()> {
        let Some(&(_, env, only)) = CONTROLLERS.iter().find(|(c, ..)| *c == self.controller) else {
            bail!(
                "field `warm_start.controller` = {:?}: unknown controller; known: {}",
                self.controller,
                CONTROLLERS.map(|(c, ..)| c).join(", ")
            );
        };
        if config.env.name != env {
            bail!(
                "field `warm_start.controller` = {:?}: it drives the {env} env, not {:?}",
                self.controller,
                config.env.name
            );
        }
        if let Some(only) = only
            && config.env.dual_arm.as_ref().map(|d| d.task) != Some(only)
        {
            bail!(
                "field `warm_start.controller` = {:?}: it demonstrates the {} task only",
                self.controller,
                only.name()
            );
        }
        if self.episodes == 0 || self.episodes > 10_000 {
            bail!("field `warm_start.episodes` = {}: must be in [1, 10000]", self.episodes);
        }
        if !(self.action_noise.is_finite() && (0.0..=1.0).contains(&self.action_noise)) {
            bail!("field `warm_start.action_noise` = {}: must be in [0, 1]", self.action_noise);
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
    if ws.keep_demos {
        trainer.keep_demos();
    }
    if config.env.name == "dual_arm" {
        // The env's own script for its task (`validate` matched the two);
        // its scripted partner and hand start afresh at each reset.
        let act = |e: &mut DualArmEnv, _| e.scripted_action().expect("validate: a task with a script");
        return wrapped(config, ws, trainer, clone_actor, config.env.dual_arm()?, act);
    }
    let quad = config.env.quadruped()?;
    let mut controller = BaselineTrot::new(quad.model(), TrotConfig::default())?;
    let trot = move |q: &mut QuadrupedEnv, first: bool| {
        if first {
            controller.reset();
        }
        controller.act(q)
    };
    wrapped(config, ws, trainer, clone_actor, quad, trot)
}

/// Demonstrates on `env` inside the run's random inputs and selection;
/// `act` reads the controller's action from the bare env inside them.
fn wrapped<E: Env + Catalogue>(
    config: &RunConfig,
    ws: &WarmStart,
    trainer: &mut Trainer,
    clone_actor: bool,
    env: E,
    mut act: impl FnMut(&mut E, bool) -> Vec<f32>,
) -> Result<WarmStartReport> {
    let k = config.env.random_inputs;
    match (&config.env.select, k) {
        (None, 0) => demonstrate(config, ws, trainer, clone_actor, env, act),
        (None, _) => {
            let env = RandomInputs::new(env, k)?;
            demonstrate(config, ws, trainer, clone_actor, env, |e, f| act(e.inner_mut(), f))
        }
        (Some(vars), 0) => {
            let env = SelectObs::new(env, vars)?;
            demonstrate(config, ws, trainer, clone_actor, env, |e, f| act(e.inner_mut(), f))
        }
        (Some(vars), _) => {
            let env = SelectObs::new(RandomInputs::new(env, k)?, vars)?;
            demonstrate(config, ws, trainer, clone_actor, env, |e, f| act(e.inner_mut().inner_mut(), f))
        }
    }
}

fn demonstrate<E: Env>(
    config: &RunConfig,
    ws: &WarmStart,
    trainer: &mut Trainer,
    clone_actor: bool,
    mut env: E,
    mut act: impl FnMut(&mut E, bool) -> Vec<f32>,
) -> Result<WarmStartReport> {
    env.begin_epoch(0);
    // Streams apart from training's and evaluation's episode seeds.
    let mut rng = seeded_rng(config.train.seed ^ 0x5741_524D_5354_4152);
    let (mut obs_rows, mut labels) = (Vec::new(), Vec::new());
    let (mut returns, mut falls) = (0.0, 0);
    for episode in 0..ws.episodes {
        let noise = ws.action_noise * rng.random_range(0.0..=1.0);
        let mut obs = env.reset(Some(rng.random()));
        let mut first = true;
        loop {
            let label = act(&mut env, std::mem::take(&mut first));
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::run_config::RunConfig;

    fn with_warm_start(env: &str, controller: &str) -> String {
        format!("{env}\n[warm_start]\ncontroller = \"{controller}\"\nepisodes = 2\naction_noise = 0.05\n")
    }

    #[test]
    fn a_controller_demonstrates_only_its_own_env_and_task() {
        let p = Path::new("x.toml");
        let pendulum = "[env]\nname = \"pendulum\"";
        let err = RunConfig::parse(&with_warm_start(pendulum, "baseline_pusher"), p).unwrap_err().to_string();
        assert!(err.contains("warm_start.controller") && err.contains("dual_arm"), "{err}");
        let err = RunConfig::parse(&with_warm_start(pendulum, "baseline_dance"), p).unwrap_err().to_string();
        assert!(
            err.contains("baseline_dance") && err.contains("baseline_trot, baseline_pusher, baseline_grasp"),
            "{err}"
        );
        let grasp =
            "[env]\nname = \"dual_arm\"\n[env.dual_arm]\ntask = \"grasp\"\nreward = \"configs/rewards/grasp.toml\"";
        let err = RunConfig::parse(&with_warm_start(grasp, "baseline_pusher"), p).unwrap_err().to_string();
        assert!(err.contains("pregrasp task only"), "{err}");
        let pregrasp = grasp.replace("\"grasp\"", "\"pregrasp\"").replace("grasp.toml", "pregrasp.toml");
        RunConfig::parse(&with_warm_start(&pregrasp, "baseline_pusher"), p).unwrap();
        let err = RunConfig::parse(&with_warm_start(&pregrasp, "baseline_grasp"), p).unwrap_err().to_string();
        assert!(err.contains("grasp task only"), "{err}");
        RunConfig::parse(&with_warm_start(grasp, "baseline_grasp"), p).unwrap();
    }

    /// The learner configs parse and validate; `keep_demos` is read, and
    /// left out of a config that does not set it (so recorded configs'
    /// `config.toml` stay as they were).
    #[test]
    fn learner_configs_load_and_keep_demos_round_trips() {
        let root = crate::workspace_root();
        let demos = RunConfig::load(&root.join("configs/learner/trot_finetune_ln_demos.toml")).unwrap();
        demos.validate().unwrap();
        assert!(demos.warm_start.as_ref().unwrap().keep_demos);
        assert_eq!(demos.sac.critic_norm, mes_nn::Norm::Layer);
        assert!(demos.to_toml().contains("keep_demos = true"));
        let plain = RunConfig::load(&root.join("configs/experts/trot.toml")).unwrap();
        assert!(!plain.warm_start.as_ref().unwrap().keep_demos);
        let toml = plain.to_toml();
        assert!(!toml.contains("keep_demos") && !toml.contains("critic_norm"), "{toml}");
    }
}
