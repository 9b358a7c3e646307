//! The checkpoint's policy: its actor and run config from a run,
//! checkpoint or shipped-expert directory, acting deterministically.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use mes_env::Env;
use mes_pipeline::RunConfig;
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, load_actor, resolve_checkpoint, scale_action};
use mes_sim::QuadrupedEnv;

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
    crate::play::check_actor_matches_config(&actor, &config, &ck)?;
    Ok((actor, config, ck))
}

/// The deterministic (mean) action of `actor` on the `columns` of an
/// observation (all of it with `None`), scaled into `space`.
pub fn mean_action<'a>(
    actor: &'a PolicyNet,
    space: &mes_env::BoxSpace,
    columns: Option<Vec<usize>>,
) -> impl FnMut(&[f32]) -> Vec<f32> + use<'a> {
    let space = space.clone();
    let d = space.dim();
    let mut ws = PolicyWorkspace::new(actor);
    let (mut raw, mut squashed, mut picked) = (vec![0.0f32; 2 * d], vec![0.0f32; d], Vec::new());
    move |obs| {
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

/// [`mean_action`] in the quadruped's episode loops.
pub(super) fn network_policy<'a>(
    actor: &'a PolicyNet,
    env: &QuadrupedEnv,
    columns: Option<Vec<usize>>,
) -> impl FnMut(&QuadrupedEnv, &[f32]) -> Vec<f32> + use<'a> {
    let mut act = mean_action(actor, env.action_space(), columns);
    move |_, obs| act(obs)
}

/// The actor's input and output widths where its kind tells them.
pub(super) fn actor_dims(actor: &PolicyNet) -> Option<(usize, usize)> {
    match actor {
        PolicyNet::Mlp(n) => Some((n.config().sizes[0], *n.config().sizes.last()?)),
        PolicyNet::Mela(n) => Some((n.config().obs_dim, *n.config().expert.sizes.last()?)),
        PolicyNet::Moe(_) => None,
    }
}
