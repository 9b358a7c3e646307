//! `cargo xtask evaluate`: a trained policy on a fixed evaluation suite
//! (`trot` or `gait_recovery`) under Table 1's dynamics randomisation at
//! full scale, on held-out episode seeds; prints one JSON line.
//!
//! `--checkpoint` takes a run directory (`cargo xtask train --out`), one of
//! its checkpoint directories (`checkpoints/epoch-N`), or a shipped-expert
//! directory: `config.toml` (the run config) and `actor.safetensors`, with
//! `actor_kind` (a file holding `mlp`, `mela` or `moe`; `mlp` when absent)
//! or a checkpoint's `state.json`.
//!
//! The env is the checkpoint's (its simulator and observation), with the
//! suite's task: the config's own when it is that task (the robust task's
//! parts otherwise, else the shipped reward files), `episode_s` the suite's
//! (trot 10 s, gait recovery 5 s), the `--ranges` preset at full scale
//! (`training` or `testing` of Table 1, no curriculum scaling), no pushes,
//! the regularisation weights of the curriculum's last stage, faults as
//! configured. The policy acts deterministically, `tanh(mu)`. Episode `i`
//! uses [`held_out_seed`]`(--seed, i)`. Episodes may run on several
//! threads; each depends only on its seed, and results are kept in order,
//! so the numbers do not depend on `--threads`.

mod grasp;
mod robust;
mod suites;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mes_env::{Catalogue, Env};
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, load_actor, resolve_checkpoint, scale_action};
use mes_sim::tasks::{RobustStarts, TaskConfig};
use mes_sim::{
    FaultConfig, FaultKind, QuadrupedEnv, Randomisation, RandomisationConfig, Reference, Scene, SensorFault,
};
use serde::Serialize;

use mes_pipeline::{EnvSpec, RunConfig, workspace_root};
pub use robust::*;
pub use suites::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Suite {
    /// Trot from the trot task's reference starts, 10 s episodes.
    Trot,
    /// Stand up from the gait-recovery task's fallen starts (prone, supine, on a side where it draws those), 5 s episodes.
    #[value(name = "gait_recovery", alias = "gait-recovery")]
    GaitRecovery,
    /// Robust locomotion (section 5.5): 20 s from prone, supine, a side or
    /// standing; success is upright within 5 s, then trotting at the
    /// reference speed (within 0.15 m/s) without falling again.
    Robust,
    /// A dual-arm grasp-task run on held-out cells: both fingers on the box
    /// at the end of a full-length episode (`evaluate/grasp.rs`).
    Grasp,
}

impl Suite {
    pub fn name(self) -> &'static str {
        match self {
            Suite::Trot => "trot",
            Suite::GaitRecovery => "gait_recovery",
            Suite::Robust => "robust",
            Suite::Grasp => "grasp",
        }
    }

    pub fn episode_s(self) -> f64 {
        match self {
            Suite::Trot => 10.0,
            Suite::GaitRecovery => 5.0,
            Suite::Robust => ROBUST_EPISODE_S,
            // The run's own episode length; not used to build an env here.
            Suite::Grasp => 6.0,
        }
    }

    fn default_episodes(self) -> usize {
        match self {
            Suite::Trot => 20,
            Suite::GaitRecovery => 50,
            Suite::Robust => 40,
            Suite::Grasp => 60,
        }
    }
}

/// Table 1's randomisation sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Ranges {
    Training,
    Test,
}

impl Ranges {
    pub fn name(self) -> &'static str {
        match self {
            Ranges::Training => "training",
            Ranges::Test => "test",
        }
    }

    /// The `Randomisation` preset name.
    fn preset(self) -> &'static str {
        match self {
            Ranges::Training => "training",
            Ranges::Test => "testing",
        }
    }
}

/// A sensor and actuator fault of section 5.5.2, on one joint (`LF_KFE`):
/// its position and velocity sensors and its actuator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FaultArg {
    /// Gaussian noise: 0.1 rad, 1 rad/s, 0.2 action units.
    Noise,
    /// Dead sensors (0) and the actuator jammed at its zero command.
    Zero,
    /// Erroneous readings and jerky commands, uniform over the joint's
    /// range (-2.7..0 rad), +-10 rad/s and [-1, 1].
    Uniform,
}

/// The faulty joint, canonical index (`LF_KFE`).
pub const FAULT_JOINT: usize = 2;

impl FaultArg {
    pub fn name(self) -> &'static str {
        match self {
            FaultArg::Noise => "noise",
            FaultArg::Zero => "zero",
            FaultArg::Uniform => "uniform",
        }
    }

    fn config(self) -> FaultConfig {
        let (q, qd, a) = match self {
            FaultArg::Noise => {
                (FaultKind::Noise { std: 0.1 }, FaultKind::Noise { std: 1.0 }, FaultKind::Noise { std: 0.2 })
            }
            FaultArg::Zero => (FaultKind::Zero, FaultKind::Zero, FaultKind::Zero),
            FaultArg::Uniform => (
                FaultKind::Uniform { low: -2.7, high: 0.0 },
                FaultKind::Uniform { low: -10.0, high: 10.0 },
                FaultKind::Uniform { low: -1.0, high: 1.0 },
            ),
        };
        let sensor = |var: &str, kind| SensorFault { var: var.into(), channels: vec![FAULT_JOINT], kind };
        FaultConfig {
            sensor: vec![sensor("joint_pos", q), sensor("joint_vel", qd)],
            actuator: vec![mes_sim::ActuatorFault { joints: vec![FAULT_JOINT], kind: a }],
        }
    }
}

/// The unseen test scenes of section 5.5.1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SceneArg {
    Flat,
    /// 60 planks up to 4 cm high ahead of the start (x 0.3..3 m).
    Planks,
    /// Friction at 20% of nominal from x = 0.3 m for 3 m, 2 m wide.
    Slippery,
}

impl SceneArg {
    pub fn name(self) -> &'static str {
        match self {
            SceneArg::Flat => "flat",
            SceneArg::Planks => "planks",
            SceneArg::Slippery => "slippery",
        }
    }

    fn scene(self) -> Scene {
        match self {
            SceneArg::Flat => Scene::Flat,
            SceneArg::Planks => Scene::Planks { count: 60, max_height: 0.04, seed: 0 },
            SceneArg::Slippery => Scene::Slippery { start: 0.3, length: 3.0, friction_ratio: 0.2 },
        }
    }
}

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

#[derive(clap::Args)]
pub struct EvaluateArgs {
    /// A run directory, one of its checkpoint directories, or a shipped-expert
    /// directory holding `config.toml` and `actor.safetensors` (plus
    /// `actor_kind`: mlp, mela or moe; mlp when absent).
    #[arg(long)]
    pub checkpoint: PathBuf,
    #[arg(long, value_enum)]
    pub suite: Suite,
    /// Episodes, at least 1 (default: 20 for trot, 50 for gait_recovery,
    /// 40 for robust, 60 for grasp).
    #[arg(long, value_parser = crate::cli::parse_count, allow_hyphen_values = true)]
    pub episodes: Option<usize>,
    /// Picks the held-out episode seeds: episode i resets with
    /// (seed ^ 0x6A09E667F3BCC909) * 0x94D049BB133111EB + i (wrapping).
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Dynamics randomisation of Table 1 at full scale: training or test.
    #[arg(long, value_enum, default_value_t = Ranges::Training)]
    pub ranges: Ranges,
    /// Random pushes on the base: up to 15 N s every 2 to 5 s.
    #[arg(long)]
    pub pushes: bool,
    /// A sensor and actuator fault on joint LF_KFE (section 5.5.2).
    #[arg(long, value_enum)]
    pub fault: Option<FaultArg>,
    /// The ground (section 5.5.1).
    #[arg(long, value_enum, default_value_t = SceneArg::Flat)]
    pub scene: SceneArg,
    /// Episodes run on this many threads (the numbers do not depend on it).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    #[command(flatten)]
    pub output: crate::report::Output,
}

/// The seed of held-out evaluation episode `i`: another mixing constant
/// than training's episodes (`train.seed * 0x9E3779B97F4A7C15 + k`) and
/// evaluations (`mes_sac::eval_seed`), and `seed` salted so that seed 0
/// does not start at 0.
pub fn held_out_seed(seed: u64, i: u64) -> u64 {
    (seed ^ 0x6A09_E667_F3BC_C909).wrapping_mul(0x94D0_49BB_1331_11EB).wrapping_add(i)
}

/// The quadruped task a suite runs, from the run's task where it has that
/// skill; `None` for the dual arm's grasp suite.
fn suite_task(suite: Suite, task: Option<&TaskConfig>) -> Option<TaskConfig> {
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
        (Suite::GaitRecovery, Some(t @ TaskConfig::GaitRecovery { .. })) => t.clone(),
        (Suite::GaitRecovery, Some(TaskConfig::RobustLocomotion { recovery_reward, .. })) => {
            TaskConfig::GaitRecovery { reward: recovery_reward.clone() }
        }
        (Suite::GaitRecovery, _) => TaskConfig::GaitRecovery { reward: "configs/rewards/gait_recovery.toml".into() },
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
    sim.randomisation = RandomisationConfig { preset: ranges.preset().into(), ..RandomisationConfig::default() };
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

/// The actor and run config of a run, checkpoint or shipped-expert
/// directory, and the directory they came from.
pub fn load_policy(dir: &Path) -> Result<(PolicyNet, RunConfig, PathBuf)> {
    let (actor, ck) = match resolve_checkpoint(dir) {
        Ok(_) => load_actor(dir).with_context(|| format!("loading the actor of {}", dir.display()))?,
        Err(e) => {
            let weights = dir.join("actor.safetensors");
            if !(weights.is_file() && dir.join("config.toml").is_file()) {
                bail!(
                    "{}: not a run or checkpoint directory ({e}), nor a shipped expert (config.toml and actor.safetensors)",
                    dir.display()
                );
            }
            let kind = match std::fs::read_to_string(dir.join("actor_kind")) {
                Ok(text) => text.trim().to_owned(),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => "mlp".into(),
                Err(e) => return Err(e).with_context(|| format!("reading {}", dir.join("actor_kind").display())),
            };
            (PolicyNet::load(&kind, &weights)?, dir.to_path_buf())
        }
    };
    let config = RunConfig::load(&ck.join("config.toml"))?;
    crate::play::check_actor_matches_config(&actor, &config, &ck)?;
    Ok((actor, config, ck))
}

/// The deterministic (mean) action of `actor` on the `columns` of an
/// observation (all of it with `None`), scaled into `space`.
pub fn mean_action<'a>(
    actor: &'a PolicyNet,
    space: &mes_env::BoxSpace,
    columns: Option<Vec<usize>>,
) -> impl FnMut(&[f32]) -> Vec<f32> + use<'a> {
    let space = space.clone();
    let d = space.dim();
    let mut ws = PolicyWorkspace::new(actor);
    let (mut raw, mut squashed, mut picked) = (vec![0.0f32; 2 * d], vec![0.0f32; d], Vec::new());
    move |obs| {
        let input = match &columns {
            Some(c) => {
                picked.clear();
                picked.extend(c.iter().map(|&j| obs[j]));
                &picked[..]
            }
            None => obs,
        };
        forward_one(actor, input, &mut ws, &mut raw);
        for j in 0..d {
            squashed[j] = raw[j].tanh();
        }
        let mut a = vec![0.0f32; d];
        scale_action(&squashed, space.low(), space.high(), &mut a);
        a
    }
}

/// [`mean_action`] in the quadruped's episode loops.
fn network_policy<'a>(
    actor: &'a PolicyNet,
    env: &QuadrupedEnv,
    columns: Option<Vec<usize>>,
) -> impl FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + use<'a> {
    let mut act = mean_action(actor, env.action_space(), columns);
    move |_, obs| act(obs)
}

/// The actor's input and output widths where its kind tells them.
fn actor_dims(actor: &PolicyNet) -> Option<(usize, usize)> {
    match actor {
        PolicyNet::Mlp(n) => Some((n.config().sizes[0], *n.config().sizes.last()?)),
        PolicyNet::Mela(n) => Some((n.config().obs_dim, *n.config().expert.sizes.last()?)),
        PolicyNet::Moe(_) => None,
    }
}

/// Runs `episode` once per seed on `threads` threads, each with its own
/// worker from `make`, one progress tick per episode; results in seed order.
fn run_episodes<T: Send, W: FnMut(u64) -> T>(
    seeds: &[u64],
    threads: usize,
    bar: &ProgressBar,
    make: &(dyn Fn() -> Result<W> + Sync),
) -> Result<Vec<T>> {
    let threads = threads.clamp(1, seeds.len().max(1));
    let mut out: Vec<Option<T>> = std::iter::repeat_with(|| None).take(seeds.len()).collect();
    let parts: Vec<Result<Vec<(usize, T)>>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                s.spawn(move || -> Result<Vec<(usize, T)>> {
                    let mut worker = make()?;
                    let mut done = Vec::new();
                    for (i, &seed) in seeds.iter().enumerate().skip(t).step_by(threads) {
                        done.push((i, worker(seed)));
                        bar.inc(1);
                    }
                    Ok(done)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("an evaluation thread panicked")).collect()
    });
    for part in parts {
        for (i, r) in part? {
            out[i] = Some(r);
        }
    }
    Ok(out.into_iter().map(|r| r.expect("every episode ran")).collect())
}

#[derive(Serialize)]
struct Output<'a, R: Serialize> {
    suite: &'a str,
    checkpoint: String,
    episodes: usize,
    seed: u64,
    ranges: &'a str,
    pushes: bool,
    fault: Option<&'a str>,
    scene: &'a str,
    #[serde(flatten)]
    report: R,
}

impl<'a> Output<'a, ()> {
    fn with<R: Serialize>(self, report: R) -> Output<'a, R> {
        let Output { suite, checkpoint, episodes, seed, ranges, pushes, fault, scene, .. } = self;
        Output { suite, checkpoint, episodes, seed, ranges, pushes, fault, scene, report }
    }
}

/// The JSON line of `cargo xtask evaluate`.
pub fn evaluate(args: &EvaluateArgs, bar: &ProgressBar) -> Result<String> {
    let episodes = args.episodes.unwrap_or(args.suite.default_episodes());
    if episodes == 0 {
        bail!("--episodes 0: evaluate at least one episode");
    }
    if args.threads == 0 {
        bail!("--threads 0: use at least one thread");
    }
    if args.suite == Suite::Grasp {
        return grasp::evaluate(args, episodes);
    }
    let (actor, config, dir) = load_policy(&args.checkpoint)?;
    if config.env.random_inputs > 0 {
        bail!(
            "{}: `env.random_inputs` = {}: the evaluation suites feed no random inputs",
            dir.display(),
            config.env.random_inputs
        );
    }
    let conditions = Conditions { ranges: args.ranges, pushes: args.pushes, fault: args.fault, scene: args.scene };
    let (probe, _) = eval_env_in(&config.env, args.suite, &conditions, args.suite.episode_s())?;
    let columns = match &config.env.select {
        Some(vars) => Some(probe.layout().columns(vars).map_err(|e| anyhow!("field `env.select`: {e}"))?),
        None => None,
    };
    let obs_dim = columns.as_ref().map_or(probe.observation_space().dim(), Vec::len);
    let act_dim = probe.action_space().dim();
    if let Some((i, o)) = actor_dims(&actor)
        && (i != obs_dim || o != 2 * act_dim)
    {
        bail!(
            "{}: the actor maps {i} inputs to {o} outputs; the env has {obs_dim} observations and {act_dim} actions",
            dir.display()
        );
    }
    drop(probe);
    let seeds: Vec<u64> = (0..episodes as u64).map(|i| held_out_seed(args.seed, i)).collect();
    bar.set_length(episodes as u64);
    let (suite, episode_s) = (args.suite, args.suite.episode_s());
    let (actor, env_spec, columns, conditions) = (&actor, &config.env, &columns, &conditions);
    let checkpoint = dir.display().to_string();
    let head = Output {
        suite: suite.name(),
        checkpoint,
        episodes,
        seed: args.seed,
        ranges: args.ranges.name(),
        pushes: args.pushes,
        fault: args.fault.map(FaultArg::name),
        scene: args.scene.name(),
        report: (),
    };
    let line = match suite {
        Suite::Trot => {
            let eps = run_episodes(&seeds, args.threads, bar, &|| {
                let (mut env, reference) = eval_env_in(env_spec, suite, conditions, episode_s)?;
                let reference = reference.expect("the trot suite has a reference");
                let mut policy = network_policy(actor, &env, columns.clone());
                Ok(move |seed| trot_episode(&mut env, &mut policy, seed, &reference))
            })?;
            serde_json::to_string(&head.with(TrotReport::from_episodes(&eps)))?
        }
        Suite::GaitRecovery => {
            let eps = run_episodes(&seeds, args.threads, bar, &|| {
                let (mut env, _) = eval_env_in(env_spec, suite, conditions, episode_s)?;
                let mut policy = network_policy(actor, &env, columns.clone());
                Ok(move |seed| recovery_episode(&mut env, &mut policy, seed))
            })?;
            serde_json::to_string(&head.with(RecoveryReport::from_episodes(&eps)))?
        }
        Suite::Grasp => bail!("the grasp suite is evaluated by evaluate/grasp.rs"),
        Suite::Robust => {
            let eps = run_episodes(&seeds, args.threads, bar, &|| {
                let (mut env, reference) = eval_env_in(env_spec, suite, conditions, episode_s)?;
                let reference = reference.expect("the robust suite has a reference");
                let mut policy = network_policy(actor, &env, columns.clone());
                Ok(move |seed| robust_episode(&mut env, &mut policy, seed, &reference))
            })?;
            let (probe, reference) = eval_env_in(env_spec, suite, conditions, episode_s)?;
            drop(probe);
            let v_ref = reference_speed(&reference.expect("the robust suite has a reference"));
            serde_json::to_string(&head.with(RobustReport::from_episodes(&eps, v_ref)))?
        }
    };
    Ok(line)
}

pub fn run(args: &EvaluateArgs) -> Result<()> {
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template("{bar:30} episode {pos}/{len} [{elapsed_precise}]").expect("template"));
    let line = evaluate(args, &bar)?;
    bar.finish_and_clear();
    let json: serde_json::Value = serde_json::from_str(&line)?;
    let title = format!(
        "{} suite, {} held-out episodes of {} ({} ranges{}{}, {} scene)",
        json["suite"].as_str().unwrap_or("?"),
        json["episodes"],
        json["checkpoint"].as_str().unwrap_or("?"),
        json["ranges"].as_str().unwrap_or("?"),
        if args.pushes { ", pushes" } else { "" },
        json["fault"].as_str().map(|f| format!(", {f} fault")).unwrap_or_default(),
        json["scene"].as_str().unwrap_or("?"),
    );
    let skip = ["suite", "checkpoint", "episodes", "seed", "ranges", "pushes", "fault", "scene"];
    crate::report::finish(args.output, &json, &crate::report::fields(title, &json, &skip), None)
}
