//! `cargo xtask train` and `cargo xtask eval`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mes_sac::{evaluate_policy, load_actor, mean_std};

use mes_pipeline::{RunConfig, run_summary, train_run};

use crate::report::{self, Output, Table};

#[derive(clap::Args)]
pub struct TrainArgs {
    /// The run config (e.g. configs/pendulum.toml).
    #[arg(long, required_unless_present_any = ["resume", "resume_from"])]
    config: Option<PathBuf>,
    /// Overrides `train.seed`.
    #[arg(long, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: Option<u64>,
    /// Output directory (default: runs/<config name>-s<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overrides `train.epochs`.
    #[arg(long)]
    epochs: Option<usize>,
    /// Overrides `train.threads` (results do not depend on it).
    #[arg(long)]
    threads: Option<usize>,
    /// Continue the run in this directory from its latest checkpoint.
    #[arg(long, conflicts_with_all = ["config", "seed", "out", "resume_from"])]
    resume: Option<PathBuf>,
    /// Continue training a shipped expert (e.g. assets/experts/trot) into a
    /// new run directory `--out`; its replay buffer is refilled first.
    #[arg(long, requires = "out", conflicts_with_all = ["config", "seed"])]
    resume_from: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// With `--resume`: continue although the run's `config.toml` differs
    /// from the one its checkpoint was trained with (the differing lines
    /// are printed and kept in `config_changes.log`).
    #[arg(long, requires = "resume")]
    allow_config_change: bool,
    /// Train into `--out` even though it holds files mes did not write
    /// (they may be replaced).
    #[arg(long, conflicts_with_all = ["resume", "resume_from"])]
    force: bool,
    #[command(flatten)]
    output: Output,
}

pub fn train(args: &TrainArgs) -> Result<()> {
    let (adopted, before) = match (&args.resume_from, &args.out) {
        (Some(from), Some(out)) => (Some(out.clone()), Some(crate::ship::adopt(from, out)?)),
        _ => (None, None),
    };
    let result = train_in(args, adopted.as_ref());
    // A --resume-from that fails before its first epoch leaves nothing
    // behind: the directory would block the retry.
    if let (Err(_), Some(out), Some(before)) = (&result, &adopted, &before)
        && !out.join("log.csv").exists()
    {
        crate::ship::unadopt(out, before);
    }
    result
}

fn train_in(args: &TrainArgs, adopted: Option<&PathBuf>) -> Result<()> {
    let (config, out, resume) = match adopted.or(args.resume.as_ref()) {
        Some(dir) => {
            let path = dir.join("config.toml");
            let mut config = RunConfig::load(&path)?;
            if let Some(e) = args.epochs {
                config.train.epochs = e;
            }
            if let Some(t) = args.threads {
                config.train.threads = t;
            }
            config.validate().with_context(|| format!("{} with the command-line overrides", path.display()))?;
            if args.resume.is_some() {
                check_config_unchanged(&config, dir, args.allow_config_change)?;
            }
            (config, dir.clone(), true)
        }
        None => {
            let path = args.config.as_ref().context("--config, --resume or --resume-from is needed")?;
            let mut config = RunConfig::load(path)?;
            if let Some(s) = args.seed {
                config.train.seed = s;
            }
            if let Some(e) = args.epochs {
                config.train.epochs = e;
            }
            if let Some(t) = args.threads {
                config.train.threads = t;
            }
            config.validate().with_context(|| format!("{} with the command-line overrides", path.display()))?;
            let stem = path.file_stem().map_or("run".into(), |s| s.to_string_lossy().into_owned());
            let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{stem}-s{}", config.train.seed)));
            if out.join("checkpoints/latest").exists() {
                bail!("{} already holds a run; continue it with --resume {0} or choose another --out", out.display());
            }
            mes_sac::run_dir::claim(&out, "run", args.force)?;
            (config, out, false)
        }
    };
    let mut config = config;
    if args.quiet {
        config.train.progress = false;
    }
    run(config, &out, resume, args.output)
}

/// A resumed run trains with its directory's `config.toml`: refused when
/// that differs from the checkpoint's own (an edited learning rate would
/// otherwise apply silently from the middle of the run), except in what a
/// resume may change (`train.epochs`, `train.threads`, `train.progress`).
/// With `allow`, the differing lines are said and appended to
/// `DIR/config_changes.log`.
fn check_config_unchanged(config: &RunConfig, dir: &Path, allow: bool) -> Result<()> {
    let ck = mes_sac::resolve_checkpoint(dir)?;
    let path = ck.join("config.toml");
    let Ok(was) = RunConfig::load(&path) else { return Ok(()) };
    let normalise = |c: &RunConfig| {
        let mut c = c.clone();
        c.train.epochs = 0;
        c.train.threads = 1;
        c.train.progress = true;
        c.to_toml()
    };
    let (now, then) = (normalise(config), normalise(&was));
    if now == then {
        return Ok(());
    }
    let (a, b): (Vec<&str>, Vec<&str>) = (then.lines().collect(), now.lines().collect());
    let mut changes: Vec<String> = a.iter().filter(|l| !b.contains(l)).map(|l| format!("- {l}")).collect();
    changes.extend(b.iter().filter(|l| !a.contains(l)).map(|l| format!("+ {l}")));
    let listed = changes.join("\n");
    if !allow {
        bail!(
            "{}: config.toml differs from its checkpoint's {} (- checkpoint, + now):\n{listed}\nrestore it, or resume with --allow-config-change",
            dir.display(),
            path.display()
        );
    }
    eprintln!("resuming with a changed config (- checkpoint, + now):\n{listed}");
    let log = dir.join("config_changes.log");
    let mut text = std::fs::read_to_string(&log).unwrap_or_default();
    text.push_str(&format!("resumed from {}:\n{listed}\n", ck.display()));
    std::fs::write(&log, text).with_context(|| format!("writing {}", log.display()))
}

/// Trains (or resumes) one run into `out` and prints its summary.
pub fn run(config: RunConfig, out: &Path, resume: bool, output: Output) -> Result<()> {
    train_run(&config, out, resume)?;
    let config = &config;
    let json = run_summary(out)?;
    let mut t = Table::new(format!("trained {}", out.display()), &["epochs", "env steps", "eval return", "wall"]);
    t.row(vec![
        count(&json["epochs"]),
        count(&json["env_steps"]),
        report::mean_std(&json["eval_return_mean"], &json["eval_return_std"]),
        json["wall_s"].as_f64().map_or("-".into(), |s| format!("{s:.0} s")),
    ]);
    t.note(format!("checkpoints in {}/checkpoints, logs in {0}/log.csv", out.display()));
    if config.env.name == "quadruped" {
        t.note(format!("watch it: cargo xtask play --checkpoint {} --html {0}/replay.html", out.display()));
    }
    report::finish(output, &json, &t, Some(out))
}

/// A whole number the logs store as a float.
fn count(v: &serde_json::Value) -> String {
    v.as_f64().map_or("-".into(), |x| format!("{x:.0}"))
}

#[derive(clap::Args)]
pub struct EvalArgs {
    /// A run directory or one of its checkpoint directories.
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long, default_value_t = 10, value_parser = crate::cli::parse_count, allow_hyphen_values = true)]
    episodes: usize,
    /// Seed of the first episode; episode i uses seed + i.
    #[arg(long, default_value_t = 0, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: u64,
    #[command(flatten)]
    output: Output,
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        bail!("--episodes 0: evaluate at least one episode");
    }
    let (actor, ck) = load_actor(&args.checkpoint)?;
    let config = RunConfig::load(&ck.join("config.toml"))?;
    let mut env = config.make_env()?;
    crate::policy::check_actor_fits(&actor, env.observation_space().dim(), env.action_space().dim(), &ck)?;
    crate::policy::check_actor_matches_config(&actor, &config, &ck)?;
    let seeds: Vec<u64> = (0..args.episodes as u64).map(|i| args.seed + i).collect();
    let returns = evaluate_policy(&actor, env.as_mut(), &seeds, 100_000);
    let (mean, std) = mean_std(&returns);
    let json = serde_json::json!({"return_mean": mean, "return_std": std, "episodes": args.episodes, "checkpoint": ck.display().to_string()});
    let mut t = Table::new(format!("evaluated {}", ck.display()), &["episodes", "seeds", "return"]);
    t.row(vec![
        args.episodes.to_string(),
        format!("{}..{}", args.seed, args.seed + args.episodes as u64 - 1),
        format!("{mean:.1} ± {std:.1}"),
    ]);
    report::finish(args.output, &json, &t, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One epoch of `steps` env steps, updates from `learning_starts`, one eval episode.
    fn one_short_epoch(config: &mut RunConfig, steps: usize, learning_starts: usize, batch_size: usize) {
        config.train.epochs = 1;
        config.train.steps_per_epoch = steps;
        config.train.eval_episodes = 1;
        config.train.progress = false;
        config.sac.learning_starts = learning_starts;
        config.sac.batch_size = batch_size;
    }

    #[test]
    fn locomotion_configs_train_end_to_end() {
        let root = mes_pipeline::workspace_root();
        for name in ["trot", "gait_recovery"] {
            let mut config = RunConfig::load(&root.join(format!("configs/locomotion/{name}.toml"))).unwrap();
            one_short_epoch(&mut config, 300, 200, 64);
            let out = std::env::temp_dir().join(format!("mes-xtask-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&out);
            train_run(&config, &out, false).unwrap();
            let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
            let header = log.lines().next().unwrap();
            let prefix = if name == "trot" { "reward_locomotion.imitation.q" } else { "reward_gait_recovery.gravity" };
            assert!(header.contains(prefix), "{name}: {header}");
            assert_eq!(log.lines().count(), 2, "{name}: one epoch row");
            assert!(out.join("checkpoints/latest").exists());
            std::fs::remove_dir_all(&out).unwrap();
        }
    }

    #[test]
    fn dual_arm_configs_train_end_to_end() {
        let root = mes_pipeline::workspace_root();
        for name in ["pregrasp", "grasp", "cooperative", "grasp_near_end"] {
            let mut config = RunConfig::load(&root.join(format!("configs/dual_arm/{name}.toml"))).unwrap();
            one_short_epoch(&mut config, 200, 150, 32);
            config.sac.hidden = vec![32, 32];
            config.env.dual_arm.as_mut().unwrap().episode_s = 2.0;
            if let Some(ws) = config.warm_start.as_mut() {
                ws.episodes = 2;
                ws.clone.as_mut().unwrap().epochs = 2;
            }
            let out = std::env::temp_dir().join(format!("mes-xtask-dual-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&out);
            train_run(&config, &out, false).unwrap();
            if name == "pregrasp" {
                // The scripted tilt demonstrated both 2 s episodes.
                let ws: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(out.join("warm_start.json")).unwrap()).unwrap();
                assert_eq!(ws["transitions"], 100, "{ws}");
            }
            let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
            let header = log.lines().next().unwrap();
            let reward = name.trim_end_matches("_near_end");
            assert!(header.contains(&format!("reward_{reward}.")), "{name}: {header}");
            assert_eq!(log.lines().count(), 2, "{name}: one epoch row");
            assert!(out.join("checkpoints/latest").exists());
            // The trained policy plays in its run's env (its `env.select` applied).
            let played = out.join("played");
            crate::play_dual_arm::run(&crate::play_dual_arm::DualArmPlay {
                controller: None,
                checkpoint: Some(&out),
                seconds: 1.0,
                seed: 5,
                baseline: None,
                cell: None,
                out: Some(&played),
                html: None,
                output: crate::report::Output { json: true },
            })
            .unwrap();
            let summary: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(played.join("summary.json")).unwrap()).unwrap();
            assert_eq!(summary["seed"], 5, "{name}");
            let rows = std::fs::read_to_string(played.join("trace.csv")).unwrap().lines().count();
            assert!((2..=27).contains(&rows), "{name}: {rows} trace rows");
            std::fs::remove_dir_all(&out).unwrap();
        }
    }
}
