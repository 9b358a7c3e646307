//! Deterministic evaluation of a policy: `a = tanh(mu(s))`, mapped to the
//! env's action bounds, one episode per seed.

use std::path::Path;

use mes_env::Env;

use crate::SacError;
use crate::policy::{PolicyNet, PolicyWorkspace, forward_one};

/// Maps an action in `[-1, 1]` to the box `[low, high]`.
pub fn scale_action(a: &[f32], low: &[f32], high: &[f32], out: &mut [f32]) {
    for j in 0..a.len() {
        out[j] = low[j] + 0.5 * (a[j] + 1.0) * (high[j] - low[j]);
    }
}

/// The return of one deterministic episode per seed (capped at `max_steps` steps).
pub fn evaluate_policy(actor: &PolicyNet, env: &mut dyn Env, seeds: &[u64], max_steps: usize) -> Vec<f64> {
    rollout(actor, env, seeds, max_steps, None)
}

/// [`evaluate_policy`] that also appends every observation the policy acts on to `states`.
pub fn evaluate_policy_states(
    actor: &PolicyNet,
    env: &mut dyn Env,
    seeds: &[u64],
    max_steps: usize,
    states: &mut Vec<Vec<f32>>,
) -> Vec<f64> {
    rollout(actor, env, seeds, max_steps, Some(states))
}

/// What one deterministic evaluation episode went through: the
/// observations acted on, the actions in `[-1, 1]` (the critics' units),
/// the rewards, and whether it ended by termination (a true end) rather
/// than by its time limit.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalEpisode {
    /// `steps x obs_dim`, row-major.
    pub obs: Vec<f32>,
    /// `steps x act_dim`, row-major.
    pub actions: Vec<f32>,
    pub rewards: Vec<f64>,
    pub terminated: bool,
}

impl EvalEpisode {
    pub fn steps(&self) -> usize {
        self.rewards.len()
    }
}

/// [`evaluate_policy`] that also keeps each episode's trace (for the
/// critics' bias, [`crate::q_bias`]); the returns are the same numbers.
pub fn evaluate_policy_traced(
    actor: &PolicyNet,
    env: &mut dyn Env,
    seeds: &[u64],
    max_steps: usize,
) -> (Vec<f64>, Vec<EvalEpisode>) {
    let mut traces = Vec::with_capacity(seeds.len());
    let returns = rollout_traced(actor, env, seeds, max_steps, None, Some(&mut traces));
    (returns, traces)
}

fn rollout(
    actor: &PolicyNet,
    env: &mut dyn Env,
    seeds: &[u64],
    max_steps: usize,
    states: Option<&mut Vec<Vec<f32>>>,
) -> Vec<f64> {
    rollout_traced(actor, env, seeds, max_steps, states, None)
}

fn rollout_traced(
    actor: &PolicyNet,
    env: &mut dyn Env,
    seeds: &[u64],
    max_steps: usize,
    mut states: Option<&mut Vec<Vec<f32>>>,
    mut traces: Option<&mut Vec<EvalEpisode>>,
) -> Vec<f64> {
    let space = env.action_space().clone();
    let d = space.dim();
    let mut ws = PolicyWorkspace::new(actor);
    let (mut raw, mut a, mut env_a) = (vec![0.0f32; 2 * d], vec![0.0f32; d], vec![0.0f32; d]);
    seeds
        .iter()
        .map(|&seed| {
            let mut obs = env.reset(Some(seed));
            let mut total = 0.0;
            let mut trace = traces.is_some().then(EvalEpisode::default);
            for _ in 0..max_steps {
                forward_one(actor, &obs, &mut ws, &mut raw);
                for j in 0..d {
                    a[j] = raw[j].tanh();
                }
                scale_action(&a, space.low(), space.high(), &mut env_a);
                let st = env.step(&env_a);
                total += st.reward;
                let end = st.terminated || st.info.unstable;
                if let Some(t) = trace.as_mut() {
                    t.obs.extend_from_slice(&obs);
                    t.actions.extend_from_slice(&a);
                    t.rewards.push(st.reward);
                    t.terminated = end;
                }
                if let Some(s) = states.as_deref_mut() {
                    s.push(std::mem::take(&mut obs));
                }
                if end || st.truncated {
                    break;
                }
                obs = st.obs;
            }
            if let (Some(all), Some(t)) = (traces.as_deref_mut(), trace) {
                all.push(t);
            }
            total
        })
        .collect()
}

/// The actor of a checkpoint directory (`OUT/checkpoints/epoch-N`), or of
/// the latest checkpoint when given a run directory or its `checkpoints/`.
pub fn load_actor(dir: &Path) -> Result<(PolicyNet, std::path::PathBuf), SacError> {
    let ck = resolve_checkpoint(dir)?;
    let state_path = ck.join("state.json");
    let text =
        std::fs::read_to_string(&state_path).map_err(|source| SacError::Io { path: state_path.clone(), source })?;
    let state: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| SacError::Checkpoint { path: state_path.clone(), message: e.to_string() })?;
    let kind = state["actor_kind"]
        .as_str()
        .ok_or_else(|| SacError::Checkpoint { path: state_path.clone(), message: "no actor_kind".into() })?;
    Ok((PolicyNet::load(kind, &ck.join("actor.safetensors"))?, ck))
}

/// Finds the checkpoint directory that `dir` means.
pub fn resolve_checkpoint(dir: &Path) -> Result<std::path::PathBuf, SacError> {
    if dir.join("state.json").exists() {
        return Ok(dir.to_path_buf());
    }
    for base in [dir.join("checkpoints"), dir.to_path_buf()] {
        let latest = base.join("latest");
        if let Ok(name) = std::fs::read_to_string(&latest) {
            return Ok(base.join(name.trim()));
        }
    }
    Err(SacError::Checkpoint {
        path: dir.to_path_buf(),
        message: "no state.json and no checkpoints/latest here".into(),
    })
}
