//! `cargo xtask evaluate`: a trained policy on a fixed evaluation suite
//! (`trot`, `gait_recovery`, `robust`; the dual arm's `grasp`) under Table
//! 1's dynamics randomisation at full scale, on held-out episode seeds;
//! prints one JSON line.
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
//!
//! `args.rs` is the command line, `env.rs` the env a suite runs in,
//! `policy.rs` the checkpoint's actor acting, `episode.rs` what the suites
//! share (seeds, threads, the JSON line's head); one file per suite:
//! `trot.rs`, `gait_recovery.rs`, `robust.rs`, `grasp.rs`.

mod args;
mod env;
mod episode;
mod gait_recovery;
mod grasp;
mod robust;
mod switch;
#[cfg(test)]
mod tests;
mod trot;

use anyhow::{Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressStyle};
use mes_env::{Catalogue, Env};

pub use args::*;
pub use env::*;
pub use episode::held_out_seed;
use episode::{Output, SuiteRun};
pub use gait_recovery::*;
pub use switch::Controller;

use crate::policy::{actor_dims, load_policy};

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
    let switcher = match args.controller {
        Controller::Network => None,
        Controller::Switch => Some(switch::Switch::load(&dir)?),
    };
    let seeds: Vec<u64> = (0..episodes as u64).map(|i| held_out_seed(args.seed, i)).collect();
    bar.set_length(episodes as u64);
    let checkpoint = dir.display().to_string();
    let head = Output {
        suite: args.suite.name(),
        checkpoint,
        episodes,
        seed: args.seed,
        ranges: args.ranges.name(),
        pushes: args.pushes,
        fault: args.fault.map(FaultArg::name),
        scene: args.scene.name(),
        controller: switcher.as_ref().map(|s| format!("switch {}", s.names)),
        report: (),
    };
    let run = SuiteRun {
        suite: args.suite,
        switch: switcher.as_ref(),
        actor: &actor,
        spec: &config.env,
        columns: &columns,
        conditions: &conditions,
        seeds: &seeds,
        threads: args.threads,
        bar,
    };
    match args.suite {
        Suite::Trot => head.line(trot::report(&run)?),
        Suite::GaitRecovery => head.line(gait_recovery::report(&run)?),
        Suite::Robust => head.line(robust::report(&run)?),
        Suite::Grasp => bail!("the grasp suite is evaluated by evaluate/grasp.rs"),
    }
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
