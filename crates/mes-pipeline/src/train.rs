//! One training run: a run config into a run directory, fresh or resumed,
//! with its `[warm_start]`; and the run's one-line summary.

use std::path::Path;

use mes_sac::Trainer;

use crate::error::{Context, Result};
use crate::run_config::RunConfig;

/// Trains (or resumes) one run into `out` and returns the trainer.
pub fn train_run(config: &RunConfig, out: &Path, resume: bool) -> Result<Trainer> {
    let steps = config.train.epochs.saturating_mul(config.train.steps_per_epoch);
    if config.sac.learning_starts >= steps {
        eprintln!(
            "warning: sac.learning_starts = {} covers the whole run ({} epochs x {} steps): the policy is never updated",
            config.sac.learning_starts, config.train.epochs, config.train.steps_per_epoch
        );
    }
    let toml = config.to_toml();
    // A fresh run replaces config.toml and the logs: only in a directory
    // mes made (or a new one). A resumed run's directory is a run already
    // (one from before the marker existed gets it now).
    if resume {
        mes_sac::run_dir::mark(out, "run")?;
    } else {
        mes_sac::run_dir::claim(out, "run", false)?;
    }
    let (env, eval_env) = (config.make_env()?, config.make_env()?);
    let mut trainer = if resume {
        Trainer::resume(config.sac.clone(), config.train.clone(), env, eval_env, out, toml.clone())
            .with_context(|| format!("resuming {}", out.display()))?
    } else {
        let t = Trainer::new(config.sac.clone(), config.train.clone(), env, eval_env, out, toml.clone())?;
        std::fs::write(out.join("config.toml"), &toml).with_context(|| format!("writing {}", out.display()))?;
        t
    };
    // Fail now, not after an epoch of training, when checkpoints cannot be written.
    let probe = out.join("checkpoints").join(".writable");
    std::fs::create_dir_all(out.join("checkpoints"))
        .and_then(|()| std::fs::write(&probe, b""))
        .and_then(|()| std::fs::remove_file(&probe))
        .with_context(|| format!("{}: checkpoints cannot be written there", out.join("checkpoints").display()))?;
    // Which arithmetic each segment of the run used (results differ
    // between them): one entry per start or resume, from its epoch on.
    let compute = serde_json::json!({
        "from_epoch": trainer.epoch(),
        "precision": config.sac.precision.resolved().name(),
        "precision_asked": config.sac.precision.name(),
        "bf16_path": mes_nn::bf16_path().name(),
        "threads": config.train.threads,
    });
    let path = out.join("compute.json");
    let mut segments: Vec<serde_json::Value> = match std::fs::read_to_string(&path) {
        Ok(text) if resume => match serde_json::from_str::<serde_json::Value>(&text) {
            Ok(serde_json::Value::Array(a)) => a,
            Ok(old) => vec![old],
            Err(_) => Vec::new(),
        },
        _ => Vec::new(),
    };
    segments.retain(|s| s["from_epoch"].as_u64().is_none_or(|e| e < trainer.epoch() as u64));
    segments.push(compute);
    let text = serde_json::to_string_pretty(&segments)? + "\n";
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    if let Some(ws) = &config.warm_start {
        // A fresh run clones its actor; a resumed one whose checkpoint holds
        // no replay buffer only refills it with demonstrations (so it is not
        // bit-identical to an uninterrupted run).
        // A kept demonstration buffer is not checkpointed: a resume refills it.
        if !resume || trainer.replay_len() == 0 || ws.keep_demos {
            let report = crate::warm_start::warm_start(config, ws, &mut trainer, !resume)?;
            let name = if resume { "warm_start_refill.json" } else { "warm_start.json" };
            let text = serde_json::to_string_pretty(&report)?;
            std::fs::write(out.join(name), text).with_context(|| format!("writing {}", out.join(name).display()))?;
        }
    }
    trainer.run()?;
    Ok(trainer)
}

/// The one-line summary of a run directory, from its last logged epoch.
pub fn run_summary(out: &Path) -> Result<serde_json::Value> {
    let last = last_row(out)?;
    Ok(serde_json::json!({
        "out": out.display().to_string(),
        "epochs": last.get("epoch"),
        "env_steps": last.get("env_steps"),
        "wall_s": last.get("wall_s"),
        "eval_return_mean": last.get("eval_return_mean"),
        "eval_return_std": last.get("eval_return_std"),
    }))
}

/// The last row of `OUT/log.jsonl` (the same whether this process trained
/// the run or found it finished).
fn last_row(out: &Path) -> Result<serde_json::Value> {
    let path = out.join("log.jsonl");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let line = text.lines().last().with_context(|| format!("{}: no epochs", path.display()))?;
    serde_json::from_str(line).with_context(|| format!("parsing {}", path.display()))
}
