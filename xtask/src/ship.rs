//! `cargo xtask ship`: a run's latest checkpoint as a shipped expert under
//! `assets/experts/<name>/`: the checkpoint's files (actor, critics,
//! optimiser state, counters, run config; no replay buffer), the observation
//! variables and action mapping in `observation.json`, and a README naming
//! the command, seed and commit that produced it. Stage 2 of the pipeline,
//! `evaluate` and `play` read the directory as a checkpoint, and `train
//! --resume-from` continues training from it.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mes_sac::resolve_checkpoint;

use mes_pipeline::RunConfig;

#[derive(clap::Args)]
pub struct ShipArgs {
    /// The run directory (or checkpoint) to ship.
    #[arg(long)]
    run: PathBuf,
    /// Where the expert goes, e.g. assets/experts/trot.
    #[arg(long)]
    out: PathBuf,
    /// The exact command that produced the run, for the README.
    #[arg(long)]
    command: String,
    /// Extra README text (e.g. what it scored).
    #[arg(long, default_value = "")]
    note: String,
}

/// The files of checkpoint `dir` that a shipped expert holds: `state.json`,
/// `config.toml` and every network and optimiser file (whatever the SAC
/// variant wrote: `v*` or `q*_target`), not the replay buffer.
fn checkpoint_files(dir: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let name = entry?.file_name().to_string_lossy().into_owned();
        let network = name.ends_with(".safetensors") && name != "replay.safetensors";
        if network || name == "state.json" || name == "config.toml" {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

pub fn run(args: &ShipArgs) -> Result<()> {
    let ck = resolve_checkpoint(&args.run)?;
    let config = RunConfig::load(&ck.join("config.toml"))?;
    if ck.join("replay.safetensors").exists() {
        eprintln!("note: the replay buffer is not shipped");
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut copied = checkpoint_files(&ck)?;
    for name in &copied {
        let from = ck.join(name);
        std::fs::copy(&from, args.out.join(name)).with_context(|| format!("copying {}", from.display()))?;
    }
    if !copied.iter().any(|n| n == "actor.safetensors") || !copied.iter().any(|n| n == "state.json") {
        bail!("{}: not a checkpoint (no actor.safetensors / state.json)", ck.display());
    }
    // A stage-2 run's record of what it was synthesised from and how it started.
    let run_dir = ck.parent().filter(|p| p.ends_with("checkpoints")).and_then(Path::parent);
    for name in ["synthesis.json", "start.json"] {
        if let Some(from) = run_dir.map(|d| d.join(name)).filter(|f| f.is_file()) {
            std::fs::copy(&from, args.out.join(name)).with_context(|| format!("copying {}", from.display()))?;
            copied.push(name.to_string());
        }
    }
    let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(ck.join("state.json"))?)?;
    let kind = state.get("actor_kind").and_then(|k| k.as_str()).unwrap_or("mlp").to_owned();
    let what = if kind == "mlp" { "expert" } else { "MES policy" };
    let (observation, use_lines) = if config.env.name == "dual_arm" {
        dual_arm_observation(&config, &args.out)?
    } else {
        quadruped_observation(&config, &kind, &args.out)?
    };
    std::fs::write(args.out.join("observation.json"), serde_json::to_string_pretty(&observation)? + "\n")?;
    let commit = git_commit().unwrap_or_else(|| "unknown".into());
    let readme = format!(
        "# Shipped {what} `{name}` ({kind} actor)\n\n\
         Produced by `{command}` (seed {seed}) at commit `{commit}`; shipped from `{ck}` \
         (epoch {epoch}, {steps} env steps) with `cargo xtask ship`.\n\n\
         Files: the checkpoint (`state.json`, `config.toml`, actor, critics, optimiser state; no replay \
         buffer), `observation.json` (observation variables, action mapping).\n\n\
         {use_lines}\
         - Train on: `cargo xtask train --resume-from {out} --out runs/<name>` (a fresh replay buffer is \
           refilled first, so this is not bit-identical to the original run)\n\n{note}\n",
        name = args.out.file_name().map_or("expert".into(), |n| n.to_string_lossy().into_owned()),
        command = args.command,
        seed = config.train.seed,
        ck = ck.display(),
        epoch = state.get("epoch").map_or("?".into(), |v| v.to_string()),
        steps = state.get("env_steps").map_or("?".into(), |v| v.to_string()),
        out = args.out.display(),
        note = args.note,
    );
    std::fs::write(args.out.join("README.md"), readme)?;
    println!(
        "{}",
        serde_json::json!({"shipped": args.out.display().to_string(), "from": ck.display().to_string(), "files": copied})
    );
    Ok(())
}

/// The quadruped's observation variables and action mapping, and the
/// README's evaluate and watch lines.
fn quadruped_observation(config: &RunConfig, kind: &str, out: &Path) -> Result<(serde_json::Value, String)> {
    let suites = if kind == "mlp" { "<trot|gait_recovery>" } else { "robust" };
    let env = config.env.quadruped()?;
    let sim = config.env.sim_config();
    let observation = serde_json::json!({
        "vars": mes_env::Catalogue::layout(&env).names().collect::<Vec<_>>(),
        "obs_dim": mes_env::Env::observation_space(&env).dim(),
        "act_dim": mes_env::Env::action_space(&env).dim(),
        "action": "joint targets = nominal_stance + action_scale * a per leg joint (HAA, HFE, KFE), HAA inwards only haa_inward_scale * |a| (mes_sim::ActionMap), clamped to the joint limits",
        "nominal_stance": sim.control.nominal_stance,
        "action_scale": sim.control.action_scale,
        "haa_inward_scale": sim.control.haa_inward_scale,
        "scaling": "observations are scaled by mes_sim::catalogue::SCALES",
    });
    let out = out.display();
    let lines = format!(
        "- Evaluate: `cargo xtask evaluate --checkpoint {out} --suite {suites}`\n\
         - Watch: `cargo xtask play --checkpoint {out} --out DIR`\n"
    );
    Ok((observation, lines))
}

/// A dual-arm expert's observation (the run's selected variables) and action.
fn dual_arm_observation(config: &RunConfig, out: &Path) -> Result<(serde_json::Value, String)> {
    let env = config.env.dual_arm()?;
    let layout = mes_env::Catalogue::layout(&env);
    let (vars, obs_dim) = match &config.env.select {
        Some(vars) => (vars.clone(), layout.select(vars)?.0.dim()),
        None => (layout.names().map(str::to_owned).collect(), layout.dim()),
    };
    let task = config.env.dual_arm.as_ref().map_or("?", |d| d.task.name());
    let observation = serde_json::json!({
        "task": task,
        "vars": vars,
        "obs_dim": obs_dim,
        "act_dim": mes_env::Env::action_space(&env).dim(),
        "action": "per arm the tool pose: nominal position + position_m * a[0..3], rotation vector rotation_rad * a[3..6] applied to the nominal orientation (world frame); the grasp arm then each finger's opening, -1 closed to 1 open; DLS IK to joint targets at 25 Hz",
        "position_m": env.config().action.position_m,
        "rotation_rad": env.config().action.rotation_rad,
        "scaling": "observations are scaled by mes_sim::dual_arm::catalogue",
    });
    let lines = format!(
        "- Watch: `cargo xtask play --robot dual-arm --checkpoint {} --seconds 6 --seed S --out DIR`\n",
        out.display()
    );
    Ok((observation, lines))
}

fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git").args(["rev-parse", "--short", "HEAD"]).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

/// Makes `out` a run directory whose latest checkpoint is the shipped
/// expert `dir`, for `train --resume-from`.
pub fn adopt(dir: &Path, out: &Path) -> Result<()> {
    let ck = resolve_checkpoint(dir)?;
    if out.join("checkpoints/latest").exists() {
        bail!("{} already holds a run; continue it with --resume {0}", out.display());
    }
    let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(ck.join("state.json"))?)
        .with_context(|| format!("parsing {}", ck.join("state.json").display()))?;
    let epoch = state.get("epoch").and_then(|e| e.as_u64()).unwrap_or(0);
    let name = format!("epoch-{epoch:06}");
    let target = out.join("checkpoints").join(&name);
    std::fs::create_dir_all(&target).with_context(|| format!("creating {}", target.display()))?;
    for name in checkpoint_files(&ck)? {
        let from = ck.join(&name);
        std::fs::copy(&from, target.join(&name)).with_context(|| format!("copying {}", from.display()))?;
    }
    std::fs::copy(ck.join("config.toml"), out.join("config.toml"))?;
    std::fs::write(out.join("checkpoints/latest"), name)?;
    Ok(())
}
