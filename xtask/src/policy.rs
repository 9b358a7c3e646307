//! A trained policy as the commands load it: its actor and run config from
//! a run, checkpoint or shipped-expert directory, checked against each
//! other and against the env, acting deterministically.
pub use mes_pipeline::{check_actor_fits, check_actor_matches_config, load_policy};
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one, scale_action};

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

/// The actor's input and output widths where its kind tells them.
pub fn actor_dims(actor: &PolicyNet) -> Option<(usize, usize)> {
    match actor {
        PolicyNet::Mlp(n) => Some((n.config().sizes[0], *n.config().sizes.last()?)),
        PolicyNet::Mela(n) => Some((n.config().obs_dim, *n.config().expert.sizes.last()?)),
        PolicyNet::Moe(_) => None,
    }
}
