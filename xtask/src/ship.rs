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
    /// Replace an expert already at `--out` (also how to refresh one in
    /// place, `--run E --out E`).
    #[arg(long)]
    force: bool,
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

/// Ships into a temporary sibling of `--out`, then swaps it in: a failed
/// or killed ship leaves the old expert as it was, an expert is never a
/// mix of two checkpoints, and `--run E --out E` (with `--force`) reads
/// every file before anything of `E` changes.
pub fn run(args: &ShipArgs) -> Result<()> {
    let ck = resolve_checkpoint(&args.run)?;
    let config = RunConfig::load(&ck.join("config.toml"))?;
    let occupied = std::fs::read_dir(&args.out).is_ok_and(|mut d| d.next().is_some());
    if occupied && !args.force {
        bail!(
            "{} already holds files (an expert?): pass --force to replace it with {} (the old one stays until the new one is complete)",
            args.out.display(),
            ck.display()
        );
    }
    let copied = checkpoint_files(&ck)?;
    if !copied.iter().any(|n| n == "actor.safetensors") || !copied.iter().any(|n| n == "state.json") {
        bail!("{}: not a checkpoint (no actor.safetensors / state.json)", ck.display());
    }
    if ck.join("replay.safetensors").exists() {
        eprintln!("note: the replay buffer is not shipped");
    }
    let tmp = sibling(&args.out, "ship-tmp")?;
    let _ = std::fs::remove_dir_all(&tmp);
    let shipped = write_expert(args, &ck, &config, copied, &tmp);
    let shipped = shipped.and_then(|files| swap_in(&tmp, &args.out).map(|()| files));
    let files = match shipped {
        Ok(files) => files,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    println!(
        "{}",
        serde_json::json!({"shipped": args.out.display().to_string(), "from": ck.display().to_string(), "files": files})
    );
    Ok(())
}

/// `DIR/.NAME.TAG-PID` beside `out`.
fn sibling(out: &Path, tag: &str) -> Result<PathBuf> {
    let name = out.file_name().with_context(|| format!("--out {}: no directory name", out.display()))?;
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Ok(parent.join(format!(".{}.{tag}-{}", name.to_string_lossy(), std::process::id())))
}

/// Puts the finished `tmp` where `out` is: the old `out` moves aside,
/// `tmp` takes its name, the old one is removed (moved back if the second
/// rename fails).
fn swap_in(tmp: &Path, out: &Path) -> Result<()> {
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    if !out.exists() {
        return std::fs::rename(tmp, out).with_context(|| format!("renaming {} to {}", tmp.display(), out.display()));
    }
    let old = sibling(out, "ship-old")?;
    std::fs::rename(out, &old).with_context(|| format!("moving {} aside", out.display()))?;
    if let Err(e) = std::fs::rename(tmp, out) {
        let _ = std::fs::rename(&old, out);
        return Err(e).with_context(|| format!("renaming {} to {}", tmp.display(), out.display()));
    }
    std::fs::remove_dir_all(&old).with_context(|| format!("removing the old expert {}", old.display()))
}

/// Every file of the expert from `ck` into `dir` (made here); returns
/// the files' names.
fn write_expert(
    args: &ShipArgs,
    ck: &Path,
    config: &RunConfig,
    mut copied: Vec<String>,
    dir: &Path,
) -> Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for name in &copied {
        let from = ck.join(name);
        std::fs::copy(&from, dir.join(name)).with_context(|| format!("copying {}", from.display()))?;
    }
    mes_sac::run_dir::mark(dir, "expert")?;
    // A stage-2 run's record of what it was synthesised from and how it started.
    let run_dir = ck.parent().filter(|p| p.ends_with("checkpoints")).and_then(Path::parent);
    for name in ["synthesis.json", "start.json"] {
        if let Some(from) = run_dir.map(|d| d.join(name)).filter(|f| f.is_file()) {
            std::fs::copy(&from, dir.join(name)).with_context(|| format!("copying {}", from.display()))?;
            copied.push(name.to_string());
        }
    }
    let state = shipped_state(&ck.join("state.json"), &dir.join("state.json"))?;
    let kind = state.get("actor_kind").and_then(|k| k.as_str()).unwrap_or("mlp").to_owned();
    let what = if kind == "mlp" { "expert" } else { "MES policy" };
    let (observation, use_lines) = match config.env.name.as_str() {
        "dual_arm" => dual_arm_observation(config, &args.out)?,
        "quadruped" => quadruped_observation(config, &kind, &args.out)?,
        _ => plain_observation(config, &args.out)?,
    };
    std::fs::write(dir.join("observation.json"), serde_json::to_string_pretty(&observation)? + "\n")?;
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
    std::fs::write(dir.join("README.md"), readme)?;
    Ok(copied)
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

/// Any other env's (Pendulum's, a user's) widths, and the evaluate line.
fn plain_observation(config: &RunConfig, out: &Path) -> Result<(serde_json::Value, String)> {
    let env = config.make_env()?;
    let observation = serde_json::json!({
        "env": config.env.name,
        "obs_dim": env.observation_space().dim(),
        "act_dim": env.action_space().dim(),
    });
    Ok((observation, format!("- Evaluate: `cargo xtask eval --checkpoint {}`\n", out.display())))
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

/// Copies a checkpoint's `state.json` from `from` to `to` without its
/// replay buffer's counts: the buffer itself is never shipped, and counts
/// without a file make every later resume fail (experts shipped before
/// this held them). Returns the state.
fn shipped_state(from: &Path, to: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(from).with_context(|| format!("reading {}", from.display()))?;
    let mut state: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", from.display()))?;
    if state.get("replay").is_some_and(|r| !r.is_null()) {
        state["replay"] = serde_json::Value::Null;
        std::fs::write(to, serde_json::to_string_pretty(&state)? + "\n")
            .with_context(|| format!("writing {}", to.display()))?;
    }
    Ok(state)
}

/// Makes `out` a run directory whose latest checkpoint is the shipped
/// expert `dir`, for `train --resume-from`. Returns what it added to
/// `out`, for [`unadopt`].
pub fn adopt(dir: &Path, out: &Path) -> Result<Adopted> {
    let ck = resolve_checkpoint(dir)?;
    if out.join("checkpoints/latest").exists() {
        bail!("{} already holds a run; continue it with --resume {0}", out.display());
    }
    // The expert is copied into `out`: the same directory (or one inside
    // it) would be read while written.
    let (from, to) = (std::fs::canonicalize(dir)?, std::path::absolute(out)?);
    if to.starts_with(&from) || std::fs::canonicalize(out).is_ok_and(|o| from.starts_with(o)) {
        bail!(
            "--out {} is the expert {} itself (or inside it): --resume-from copies the expert into a new run directory; choose another --out",
            out.display(),
            dir.display()
        );
    }
    let before = Adopted::before(out);
    mes_sac::run_dir::claim(out, "run", false)?;
    let copied = (|| -> Result<()> {
        let state = ck.join("state.json");
        let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state)?)
            .with_context(|| format!("parsing {}", state.display()))?;
        let epoch = state.get("epoch").and_then(|e| e.as_u64()).unwrap_or(0);
        let name = format!("epoch-{epoch:06}");
        let target = out.join("checkpoints").join(&name);
        std::fs::create_dir_all(&target).with_context(|| format!("creating {}", target.display()))?;
        for name in checkpoint_files(&ck)? {
            let from = ck.join(&name);
            std::fs::copy(&from, target.join(&name)).with_context(|| format!("copying {}", from.display()))?;
        }
        shipped_state(&ck.join("state.json"), &target.join("state.json"))?;
        std::fs::copy(ck.join("config.toml"), out.join("config.toml"))?;
        std::fs::write(out.join("checkpoints/latest"), name)?;
        Ok(())
    })();
    match copied {
        Ok(()) => Ok(before),
        Err(e) => {
            unadopt(out, &before);
            Err(e)
        }
    }
}

/// What `out` held before [`adopt`] wrote into it.
#[derive(Debug)]
pub struct Adopted {
    /// `None`: `out` did not exist.
    entries: Option<Vec<std::ffi::OsString>>,
}

impl Adopted {
    fn before(out: &Path) -> Self {
        let entries = std::fs::read_dir(out).ok().map(|d| d.flatten().map(|e| e.file_name()).collect());
        Self { entries }
    }
}

/// Removes what [`adopt`] added to `out` (all of it if it made `out`), so
/// a `--resume-from` that failed before training leaves nothing that
/// blocks the retry.
pub fn unadopt(out: &Path, before: &Adopted) {
    match &before.entries {
        None => {
            let _ = std::fs::remove_dir_all(out);
        }
        Some(kept) => {
            for e in std::fs::read_dir(out).into_iter().flatten().flatten() {
                if !kept.contains(&e.file_name()) {
                    let p = e.path();
                    let _ = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
                }
            }
        }
    }
}
