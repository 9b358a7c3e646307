//! The pipeline's summary: every expert alone and the MES policy on the
//! stage-2 task, and how the behaviour network weighs the experts.

use std::path::{Path, PathBuf};

use crate::error::{Context, Result};
use mes_nn::{GateWorkspace, seeded_rng};
use mes_sac::{
    ActorKind, ExpertPolicy, PolicyNet, SynthesisConfig, eval_seed, evaluate_policy, evaluate_policy_states,
    load_actor, mean_std, synthesise,
};

use super::PipelineConfig;
use crate::run_config::RunConfig;
use crate::train::run_summary;

/// Stage-2 task returns of every expert alone (embedded as a one-expert
/// MELA, which acts exactly as the expert) and of the synthesised policy,
/// on the same evaluation episodes.
pub(super) fn summarise(
    config: &PipelineConfig,
    stage2: &RunConfig,
    experts: &[ExpertPolicy],
    expert_dirs: &[PathBuf],
    stage2_dir: &Path,
) -> Result<serde_json::Value> {
    let episodes = stage2.train.eval_episodes.max(1);
    let seeds: Vec<u64> = (0..episodes as u64).map(|i| eval_seed(stage2.train.seed ^ 0x7069_7065, i)).collect();
    // Episodes end at the env's own time limit; this only caps a runaway.
    let max_steps = 100_000;
    let mut env = stage2.make_env()?;
    // The difficulty (curriculum stage) the run's own last evaluation saw.
    env.begin_epoch(stage2.train.epochs.saturating_sub(1));
    let obs_dim = env.layout().dim();
    let mut rows = Vec::new();
    for (e, dir) in experts.iter().zip(expert_dirs) {
        let alone = SynthesisConfig {
            kind: ActorKind::Mela { experts: 1 },
            obs_dim,
            gate_inputs: vec![0],
            gate_hidden: vec![1],
        };
        let actor = synthesise(vec![e.clone()], &alone, &mut seeded_rng(0))?;
        let (mean, std) = mean_std(&evaluate_policy(&actor, env.as_mut(), &seeds, max_steps));
        rows.push(serde_json::json!({"policy": format!("expert {}", e.name), "run": dir.display().to_string(), "return_mean": mean, "return_std": std}));
    }
    let (mes, _) = load_actor(stage2_dir)?;
    let mut states = Vec::new();
    let (mean, std) = mean_std(&evaluate_policy_states(&mes, env.as_mut(), &seeds, max_steps, &mut states));
    rows.push(serde_json::json!({"policy": format!("MES ({})", config.stage2.blend), "run": stage2_dir.display().to_string(), "return_mean": mean, "return_std": std}));
    let start: serde_json::Value = match std::fs::read_to_string(stage2_dir.join("start.json")) {
        Ok(text) => {
            serde_json::from_str(&text).with_context(|| format!("parsing {}/start.json", stage2_dir.display()))?
        }
        Err(_) => serde_json::Value::Null,
    };
    Ok(serde_json::json!({
        "stage2": run_summary(stage2_dir)?,
        "stage2_start": start,
        "episodes": episodes,
        "stage2_task_returns": rows,
        "gate_usage": gate_usage(&mes, &states, experts),
    }))
}

/// How the behaviour network weighs each expert over the states the MES
/// policy met in the evaluation: the mean of `alpha_i`, and the share of
/// steps in which expert `i` has the largest weight.
fn gate_usage(actor: &PolicyNet, states: &[Vec<f32>], experts: &[ExpertPolicy]) -> serde_json::Value {
    let gate = match actor {
        PolicyNet::Mela(n) => n.gate(),
        PolicyNet::Moe(n) => n.gate(),
        PolicyNet::Mlp(_) => return serde_json::Value::Null,
    };
    let n = gate.num_experts();
    let mut ws = GateWorkspace::new(gate);
    let (mut alpha, mut mean, mut top) = (vec![0.0f32; n], vec![0.0f64; n], vec![0usize; n]);
    for s in states {
        gate.forward_into(s, &mut ws, &mut alpha);
        for (m, &a) in mean.iter_mut().zip(&alpha) {
            *m += f64::from(a);
        }
        let best = alpha.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1)).map_or(0, |(i, _)| i);
        top[best] += 1;
    }
    let steps = states.len().max(1) as f64;
    let rows: Vec<_> = experts
        .iter()
        .enumerate()
        .map(|(i, e)| {
            serde_json::json!({"expert": e.name, "alpha_mean": mean[i] / steps, "largest_weight_share": top[i] as f64 / steps})
        })
        .collect();
    serde_json::json!({"steps": states.len(), "experts": rows})
}
