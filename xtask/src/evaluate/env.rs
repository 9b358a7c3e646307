//! The env a quadruped suite runs in: the checkpoint's simulator and
//! observation with the suite's task, Table 1's ranges at full scale and
//! the `Conditions` (pushes, a fault, a scene).

use anyhow::{Result, anyhow, bail};
use mes_env::Env;
use mes_pipeline::{EnvSpec, workspace_root};
use mes_sim::tasks::{RobustStarts, TaskConfig};
use mes_sim::{QuadrupedEnv, Randomisation, RandomisationConfig, Reference};

use super::args::{FaultArg, Ranges, SceneArg, Suite};

/// Random pushes of `--pushes`: up to 15 N s (0.5 m/s on the 30 kg robot)
/// every 2 to 5 s.
pub const SUITE_PUSHES_NS: [f64; 2] = [0.0, 15.0];

/// What an evaluation perturbs beyond Table 1's ranges.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conditions {
    pub ranges: Ranges,
    pub pushes: bool,
    pub fault: Option<FaultArg>,
    pub scene: SceneArg,
}

impl Conditions {
    pub fn plain(ranges: Ranges) -> Self {
        Self { ranges, pushes: false, fault: None, scene: SceneArg::Flat }
    }
}

/// The quadruped task a suite runs, from the run's task where it has that
/// skill; `None` for the dual arm's grasp suite.
pub(super) fn suite_task(suite: Suite, task: Option<&TaskConfig>) -> Option<TaskConfig> {
    Some(match (suite, task) {
        (Suite::Grasp, _) => return None,
        (Suite::Trot, Some(t @ TaskConfig::Trot { .. })) => t.clone(),
        (Suite::Trot, Some(TaskConfig::RobustLocomotion { locomotion_reward, reference, .. })) => {
            TaskConfig::Trot { reward: locomotion_reward.clone(), reference: reference.clone() }
        }
        (Suite::Trot, _) => TaskConfig::Trot {
            reward: "configs/rewards/locomotion.toml".into(),
            reference: "assets/quadruped/trot_reference.csv".into(),
        },
        // The suite's own start mix, whatever side share the run trained on.
        (Suite::GaitRecovery, Some(TaskConfig::GaitRecovery { reward, .. })) => {
            TaskConfig::GaitRecovery { reward: reward.clone(), side_share: None }
        }
        (Suite::GaitRecovery, Some(TaskConfig::RobustLocomotion { recovery_reward, .. })) => {
            TaskConfig::GaitRecovery { reward: recovery_reward.clone(), side_share: None }
        }
        (Suite::GaitRecovery, _) => {
            TaskConfig::GaitRecovery { reward: "configs/rewards/gait_recovery.toml".into(), side_share: None }
        }
        (
            Suite::Robust,
            Some(TaskConfig::RobustLocomotion {
                recovery_reward, locomotion_reward, reference, recovery_scale, ..
            }),
        ) => TaskConfig::RobustLocomotion {
            recovery_reward: recovery_reward.clone(),
            locomotion_reward: locomotion_reward.clone(),
            reference: reference.clone(),
            recovery_scale: *recovery_scale,
            starts: RobustStarts::Evaluation,
        },
        (Suite::Robust, task) => {
            let reference = match task {
                Some(TaskConfig::Trot { reference, .. }) => reference.clone(),
                _ => "assets/quadruped/trot_reference.csv".into(),
            };
            TaskConfig::RobustLocomotion {
                recovery_reward: "configs/rewards/gait_recovery.toml".into(),
                locomotion_reward: "configs/rewards/locomotion.toml".into(),
                reference,
                recovery_scale: 0.5,
                starts: RobustStarts::Evaluation,
            }
        }
    })
}

/// The evaluation env of `spec` for `suite` (see the module doc), episodes
/// of `episode_s`, and the trot task's reference for the trot suite.
#[cfg_attr(not(test), allow(dead_code))]
pub fn eval_env(
    spec: &EnvSpec,
    suite: Suite,
    ranges: Ranges,
    episode_s: f64,
) -> Result<(QuadrupedEnv, Option<Reference>)> {
    eval_env_in(spec, suite, &Conditions::plain(ranges), episode_s)
}

/// [`eval_env`] under `conditions`: pushes ([`SUITE_PUSHES_NS`]), a fault
/// (replacing the config's) and a scene.
pub fn eval_env_in(
    spec: &EnvSpec,
    suite: Suite,
    conditions: &Conditions,
    episode_s: f64,
) -> Result<(QuadrupedEnv, Option<Reference>)> {
    let ranges = conditions.ranges;
    let pushes = if conditions.pushes { SUITE_PUSHES_NS } else { [0.0, 0.0] };
    if spec.name != "quadruped" {
        bail!("`env.name` = {:?}: the evaluation suites run on the quadruped", spec.name);
    }
    let mut spec = spec.clone();
    let mut sim = spec.sim_config();
    sim.episode_s = episode_s;
    sim.randomisation = RandomisationConfig::default();
    sim.randomisation.preset = ranges.preset().into();
    sim.pushes.magnitude = pushes;
    sim.pushes.interval_s = [2.0, 5.0];
    if let Some(f) = conditions.fault {
        sim.faults = f.config();
    }
    sim.scene = conditions.scene.scene();
    for stage in &mut sim.curriculum {
        stage.push_magnitude = None;
        stage.randomisation_scale = None;
    }
    spec.sim = Some(sim);
    let Some(task) = suite_task(suite, spec.task.as_ref()) else {
        bail!("the {} suite plays a dual-arm run, not in a quadruped env", suite.name());
    };
    let reference = match &task {
        TaskConfig::Trot { reference, .. } | TaskConfig::RobustLocomotion { reference, .. } => {
            let path = if reference.is_absolute() { reference.clone() } else { workspace_root().join(reference) };
            Some(Reference::load(&path).map_err(|e| anyhow!("{e}"))?)
        }
        _ => None,
    };
    spec.task = Some(task);
    let mut env = spec.quadruped()?;
    // The curriculum's last stage (its regularisation weights), then the
    // preset at scale 1 and the suite's pushes, whatever the stages said.
    env.begin_epoch(usize::MAX);
    env.set_randomisation(Randomisation::preset(ranges.preset()).map_err(|e| anyhow!("{e}"))?)
        .map_err(|e| anyhow!("{e}"))?;
    env.set_push_magnitude(pushes).map_err(|e| anyhow!("{e}"))?;
    Ok((env, reference))
}
