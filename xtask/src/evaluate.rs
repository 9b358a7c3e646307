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

mod suites;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mes_env::{Catalogue, Env};
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, load_actor, resolve_checkpoint, scale_action};
use mes_sim::tasks::TaskConfig;
use mes_sim::{QuadrupedEnv, Randomisation, RandomisationConfig, Reference};
use serde::Serialize;

use crate::run_config::{EnvSpec, RunConfig, workspace_root};
pub use suites::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Suite {
    /// Trot from the trot task's reference starts, 10 s episodes.
    Trot,
    /// Stand up from the gait-recovery task's fallen starts (prone, supine, on a side where it draws those), 5 s episodes.
    #[value(name = "gait_recovery", alias = "gait-recovery")]
    GaitRecovery,
}

impl Suite {
    pub fn name(self) -> &'static str {
        match self {
            Suite::Trot => "trot",
            Suite::GaitRecovery => "gait_recovery",
        }
    }

    pub fn episode_s(self) -> f64 {
        match self {
            Suite::Trot => 10.0,
            Suite::GaitRecovery => 5.0,
        }
    }

    fn default_episodes(self) -> usize {
        match self {
            Suite::Trot => 20,
            Suite::GaitRecovery => 50,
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

#[derive(clap::Args)]
pub struct EvaluateArgs {
    /// A run directory, one of its checkpoint directories, or a shipped-expert
    /// directory holding `config.toml` and `actor.safetensors` (plus
    /// `actor_kind`: mlp, mela or moe; mlp when absent).
    #[arg(long)]
    pub checkpoint: PathBuf,
    #[arg(long, value_enum)]
    pub suite: Suite,
    /// Episodes, at least 1 (default: 20 for trot, 50 for gait_recovery).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Picks the held-out episode seeds: episode i resets with
    /// (seed ^ 0x6A09E667F3BCC909) * 0x94D049BB133111EB + i (wrapping).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Dynamics randomisation of Table 1 at full scale: training or test.
    #[arg(long, value_enum, default_value_t = Ranges::Training)]
    pub ranges: Ranges,
    /// Episodes run on this many threads (the numbers do not depend on it).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

/// The seed of held-out evaluation episode `i`: another mixing constant
/// than training's episodes (`train.seed * 0x9E3779B97F4A7C15 + k`) and
/// evaluations (`mes_sac::eval_seed`), and `seed` salted so that seed 0
/// does not start at 0.
pub fn held_out_seed(seed: u64, i: u64) -> u64 {
    (seed ^ 0x6A09_E667_F3BC_C909).wrapping_mul(0x94D0_49BB_1331_11EB).wrapping_add(i)
}

/// The task a suite runs, from the run's task where it has that skill.
fn suite_task(suite: Suite, task: Option<&TaskConfig>) -> TaskConfig {
    match (suite, task) {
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
    }
}

/// The evaluation env of `spec` for `suite` (see the module doc), episodes
/// of `episode_s`, and the trot task's reference for the trot suite.
pub fn eval_env(
    spec: &EnvSpec,
    suite: Suite,
    ranges: Ranges,
    episode_s: f64,
) -> Result<(QuadrupedEnv, Option<Reference>)> {
    if spec.name != "quadruped" {
        bail!("`env.name` = {:?}: the evaluation suites run on the quadruped", spec.name);
    }
    let mut spec = spec.clone();
    let mut sim = spec.sim_config();
    sim.episode_s = episode_s;
    sim.randomisation = RandomisationConfig { preset: ranges.preset().into(), ..RandomisationConfig::default() };
    sim.pushes.magnitude = [0.0, 0.0];
    for stage in &mut sim.curriculum {
        stage.push_magnitude = None;
        stage.randomisation_scale = None;
    }
    spec.sim = Some(sim);
    let task = suite_task(suite, spec.task.as_ref());
    let reference = match &task {
        TaskConfig::Trot { reference, .. } => {
            let path = if reference.is_absolute() { reference.clone() } else { workspace_root().join(reference) };
            Some(Reference::load(&path).map_err(|e| anyhow!("{e}"))?)
        }
        _ => None,
    };
    spec.task = Some(task);
    let mut env = spec.quadruped()?;
    // The curriculum's last stage (its regularisation weights), then the
    // preset at scale 1 and no pushes, whatever the stages said.
    env.begin_epoch(usize::MAX);
    env.set_randomisation(Randomisation::preset(ranges.preset()).map_err(|e| anyhow!("{e}"))?)
        .map_err(|e| anyhow!("{e}"))?;
    env.set_push_magnitude([0.0, 0.0]).map_err(|e| anyhow!("{e}"))?;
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
    Ok((actor, config, ck))
}

/// The deterministic policy `tanh(mu(s))` mapped to the env's action box;
/// `columns` picks the actor's inputs from the env's observation
/// (`env.select`).
fn network_policy<'a>(
    actor: &'a PolicyNet,
    env: &QuadrupedEnv,
    columns: Option<Vec<usize>>,
) -> impl FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + use<'a> {
    let space = env.action_space().clone();
    let d = space.dim();
    let mut ws = PolicyWorkspace::new(actor);
    let (mut raw, mut squashed, mut picked) = (vec![0.0f32; 2 * d], vec![0.0f32; d], Vec::new());
    move |_, obs| {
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
    #[serde(flatten)]
    report: R,
}

impl<'a> Output<'a, ()> {
    fn with<R: Serialize>(self, report: R) -> Output<'a, R> {
        let Output { suite, checkpoint, episodes, seed, ranges, .. } = self;
        Output { suite, checkpoint, episodes, seed, ranges, report }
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
    let (actor, config, dir) = load_policy(&args.checkpoint)?;
    if config.env.random_inputs > 0 {
        bail!(
            "{}: `env.random_inputs` = {}: the evaluation suites feed no random inputs",
            dir.display(),
            config.env.random_inputs
        );
    }
    let (probe, _) = eval_env(&config.env, args.suite, args.ranges, args.suite.episode_s())?;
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
    let (suite, ranges, episode_s) = (args.suite, args.ranges, args.suite.episode_s());
    let (actor, env_spec, columns) = (&actor, &config.env, &columns);
    let checkpoint = dir.display().to_string();
    let head = Output { suite: suite.name(), checkpoint, episodes, seed: args.seed, ranges: ranges.name(), report: () };
    let line = match suite {
        Suite::Trot => {
            let eps = run_episodes(&seeds, args.threads, bar, &|| {
                let (mut env, reference) = eval_env(env_spec, suite, ranges, episode_s)?;
                let reference = reference.expect("the trot suite has a reference");
                let mut policy = network_policy(actor, &env, columns.clone());
                Ok(move |seed| trot_episode(&mut env, &mut policy, seed, &reference))
            })?;
            serde_json::to_string(&head.with(TrotReport::from_episodes(&eps)))?
        }
        Suite::GaitRecovery => {
            let eps = run_episodes(&seeds, args.threads, bar, &|| {
                let (mut env, _) = eval_env(env_spec, suite, ranges, episode_s)?;
                let mut policy = network_policy(actor, &env, columns.clone());
                Ok(move |seed| recovery_episode(&mut env, &mut policy, seed))
            })?;
            serde_json::to_string(&head.with(RecoveryReport::from_episodes(&eps)))?
        }
    };
    Ok(line)
}

pub fn run(args: &EvaluateArgs) -> Result<()> {
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template("{bar:30} episode {pos}/{len} [{elapsed_precise}]").expect("template"));
    let line = evaluate(args, &bar)?;
    bar.finish_and_clear();
    println!("{line}");
    Ok(())
}
