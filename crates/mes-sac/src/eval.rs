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

fn rollout(
    actor: &PolicyNet,
    env: &mut dyn Env,
    seeds: &[u64],
    max_steps: usize,
    mut states: Option<&mut Vec<Vec<f32>>>,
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
            for _ in 0..max_steps {
                forward_one(actor, &obs, &mut ws, &mut raw);
                for j in 0..d {
                    a[j] = raw[j].tanh();
                }
                scale_action(&a, space.low(), space.high(), &mut env_a);
                let st = env.step(&env_a);
                total += st.reward;
                if let Some(s) = states.as_deref_mut() {
                    s.push(std::mem::take(&mut obs));
                }
                if st.terminated || st.truncated || st.info.unstable {
                    break;
                }
                obs = st.obs;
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
