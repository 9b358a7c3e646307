//! `cargo xtask select-states`: Algorithm 1 of the paper (train, measure
//! relevance with Algorithm 2, drop what is not required, retrain) with
//! SAC in the loop.
//!
//! Writes `OUT/iteration-<i>/run/` (the SAC run on that iteration's
//! variables), `OUT/iteration-<i>/relevance.{json,svg}` and
//! `OUT/selection.toml` (an `[env] select = [...]` snippet for run configs).

use std::error::Error;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use mes_env::Env;
use mes_sac::{PolicyNet, eval_seed, evaluate_policy_states};
use mes_statesel::{
    MlpValue, StateSelConfig, StateSpaceTrainer, Trained, TwinQValue, ValueFunction, select_state_space,
};
use serde::Deserialize;

use mes_pipeline::train_run;
use mes_pipeline::{EnvSpec, RunConfig};

#[derive(clap::Args)]
pub struct SelectArgs {
    /// A state-selection config: `[env]`, `[sac]`, `[train]` and `[statesel]`.
    #[arg(long)]
    config: PathBuf,
    /// Overrides `train.seed`.
    #[arg(long, value_parser = crate::cli::parse_seed, allow_hyphen_values = true)]
    seed: Option<u64>,
    /// Output directory (default: runs/<config name>-s<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overrides `train.epochs` of every training.
    #[arg(long)]
    epochs: Option<usize>,
    /// Overrides `statesel.max_iterations`.
    #[arg(long)]
    max_iterations: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SelectConfig {
    env: EnvSpec,
    #[serde(default)]
    sac: mes_sac::SacConfig,
    #[serde(default)]
    train: mes_sac::TrainConfig,
    #[serde(default)]
    statesel: StateSelConfig,
    /// Demonstrations and behaviour cloning before each training (see
    /// `cargo xtask train`'s `[warm_start]`).
    #[serde(default)]
    warm_start: Option<mes_pipeline::WarmStart>,
}

/// Trains SAC on the chosen variables and hands Algorithm 2 its V and states.
struct SacTrainer {
    base: RunConfig,
    out: PathBuf,
    states: usize,
}

impl StateSpaceTrainer for SacTrainer {
    fn train(&mut self, vars: &[String], iteration: usize) -> Result<Trained, Box<dyn Error + Send + Sync>> {
        let mut config = self.base.clone();
        config.env.select = Some(vars.to_vec());
        config.validate().map_err(|e| e.to_string())?;
        let out = self.out.join(format!("iteration-{iteration}/run"));
        let resume = out.join("checkpoints/latest").exists();
        let trainer = train_run(&config, &out, resume).map_err(|e| format!("{e:#}"))?;
        let mut env = measurement_env(&config, trainer.epoch()).map_err(|e| e.to_string())?;
        let layout = env.layout().clone();
        let states = rollout_states(trainer.sac().actor(), env.as_mut(), self.states, config.train.seed);
        let sac = trainer.sac();
        let value: Box<dyn ValueFunction> = match sac.value_net() {
            Some(v) => Box::new(MlpValue::new(v.clone())?),
            None => {
                let (q1, q2) = sac.critics();
                Box::new(TwinQValue::new(sac.actor().clone(), q1.clone(), q2.clone())?)
            }
        };
        Ok(Trained { value, states, layout })
    }
}

/// The env states are measured in: the run's, at the curriculum stage its
/// last epoch trained at (`epochs` done), not the fresh env's first stage.
fn measurement_env(config: &RunConfig, epochs: usize) -> Result<Box<dyn mes_pipeline::LayoutEnv>> {
    let mut env = config.make_env()?;
    env.begin_epoch(epochs.saturating_sub(1));
    Ok(env)
}

/// At least `n` observations met while the deterministic policy runs
/// episodes with evaluation seeds (section 4.2: states measured while
/// rolling out the policy).
fn rollout_states(actor: &PolicyNet, env: &mut dyn Env, n: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut states = Vec::with_capacity(n);
    let mut episode = 0;
    while states.len() < n {
        let seeds = [eval_seed(seed, 10_000 + episode)];
        evaluate_policy_states(actor, env, &seeds, 100_000, &mut states);
        episode += 1;
    }
    states.truncate(n);
    states
}

pub fn run(args: &SelectArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.config).with_context(|| format!("reading {}", args.config.display()))?;
    let mut file: SelectConfig = toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", args.config.display()))?;
    if let Some(m) = args.max_iterations {
        file.statesel.max_iterations = m;
    }
    file.statesel.validate().map_err(|e| anyhow!("{}: {e}", args.config.display()))?;
    let mut base = RunConfig::new(file.env);
    (base.sac, base.train, base.warm_start) = (file.sac, file.train, file.warm_start);
    if let Some(s) = args.seed {
        base.train.seed = s;
    }
    if let Some(e) = args.epochs {
        base.train.epochs = e;
    }
    base.train.progress = false;
    base.validate().map_err(|e| anyhow!("{}: {e}", args.config.display()))?;
    let stem = args.config.file_stem().map_or("statesel".into(), |s| s.to_string_lossy().into_owned());
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{stem}-s{}", base.train.seed)));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let all: Vec<String> = base.make_env()?.layout().names().map(String::from).collect();
    let initial = base.env.select.clone().unwrap_or(all);
    let mut trainer = SacTrainer { base: base.clone(), out: out.clone(), states: file.statesel.measured_states };
    let mut rng = mes_nn::seeded_rng(base.train.seed ^ 0x5E1E_C7ED);
    let outcome = select_state_space(&file.statesel, &mut trainer, &initial, &mut rng)?;
    outcome.write_all(&out)?;
    write_summary(&out, &outcome)?;
    println!(
        "{}",
        serde_json::json!({
            "out": out.display().to_string(),
            "iterations": outcome.iterations,
            "converged": outcome.converged,
            "selected": outcome.vars,
        })
    );
    Ok(())
}

fn write_summary(out: &Path, outcome: &mes_statesel::SelectionOutcome) -> Result<()> {
    let first = outcome.reports.first().context("no iteration ran")?;
    let removed = first.removed_vars();
    let line = serde_json::json!({"iterations": outcome.iterations, "selected": outcome.vars, "removed_first_iteration": removed});
    std::fs::write(out.join("summary.json"), line.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mes_pipeline::workspace_root;

    /// The trot config's curriculum scales randomisation from 0 (epochs
    /// 0-19) to 1 (from epoch 50); the env as constructed has the configured
    /// ranges. States measured after 10 epochs come from the stage those
    /// epochs trained at, not from the constructed env.
    #[test]
    fn states_are_measured_at_the_trained_curriculum_stage() {
        let config = RunConfig::load(&workspace_root().join("configs/experts/trot.toml")).unwrap();
        let obs_after = |env: &mut Box<dyn mes_pipeline::LayoutEnv>| {
            env.reset(Some(3));
            (0..5).map(|_| env.step(&[0.0; 12]).obs).last().unwrap()
        };
        let mut measured = measurement_env(&config, 10).unwrap();
        let mut constructed = config.make_env().unwrap();
        let mut stage = config.make_env().unwrap();
        stage.begin_epoch(9);
        let (a, b, c) = (obs_after(&mut measured), obs_after(&mut constructed), obs_after(&mut stage));
        assert_eq!(a, c, "the stage of the last trained epoch");
        assert_ne!(a, b, "not the constructed env's full ranges");
    }
}
