//! A trained policy as the commands and the controller load it: its actor
//! and run config from a run, checkpoint or shipped-expert directory,
//! checked against each other and against the env.

use std::path::{Path, PathBuf};

use mes_sac::{PolicyNet, load_actor, resolve_checkpoint};

use crate::RunConfig;
use crate::error::{Context, Result, bail};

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
    check_actor_matches_config(&actor, &config, &ck)?;
    Ok((actor, config, ck))
}

/// A plain MLP actor whose hidden sizes are not its own run config's
/// `sac.hidden` (a file copied in from another run) is an error naming the
/// checkpoint; MES actors take their experts' sizes, not the config's.
pub fn check_actor_matches_config(actor: &PolicyNet, config: &RunConfig, dir: &Path) -> Result<()> {
    if let PolicyNet::Mlp(net) = actor {
        let sizes = &net.config().sizes;
        let hidden = &sizes[1..sizes.len() - 1];
        if hidden != config.sac.hidden.as_slice() {
            bail!(
                "{}: the actor's hidden sizes are {hidden:?}, its config.toml says `sac.hidden` = {:?}: the files come from different runs",
                dir.display(),
                config.sac.hidden
            );
        }
    }
    Ok(())
}

/// An actor of another run's shape is an error naming the checkpoint, not a
/// panic inside mes-nn.
pub fn check_actor_fits(actor: &PolicyNet, obs_dim: usize, act_dim: usize, dir: &Path) -> Result<()> {
    use mes_nn::Network;
    if actor.input_dim() != obs_dim || actor.output_dim() != 2 * act_dim {
        bail!(
            "{}: the actor reads {} values and writes {}, the env observes {obs_dim} and acts with {act_dim} (needs {} outputs)",
            dir.display(),
            actor.input_dim(),
            actor.output_dim(),
            2 * act_dim
        );
    }
    Ok(())
}
