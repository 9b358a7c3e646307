//! Stage 2 of MES (section 4.1): pre-trained experts and a fresh behaviour
//! network as one actor, which SAC then trains further as a whole.

use mes_nn::{Activation, AugmentSpec, BehaviourNet, MelaNet, Mlp, MlpConfig, MoeNet, Rng};

use crate::error::config_error;
use crate::{ActorKind, PolicyNet, SacError};

/// A stage-1 actor and the stage-2 observation columns it reads, in its
/// own input order.
#[derive(Clone, Debug)]
pub struct ExpertPolicy {
    pub name: String,
    pub net: Mlp,
    pub inputs: Vec<usize>,
}

/// How the skill-adaptive network is built from the experts.
#[derive(Clone, Debug)]
pub struct SynthesisConfig {
    /// `Mela` (eq. 15) or `Moe` (eq. 17); the expert count must match.
    pub kind: ActorKind,
    /// Width of the stage-2 observation.
    pub obs_dim: usize,
    /// Observation columns of the behaviour state `s^B`.
    pub gate_inputs: Vec<usize>,
    /// Hidden sizes of the behaviour network (paper: 256, 256).
    pub gate_hidden: Vec<usize>,
}

/// The stage-2 actor. MELA blends parameters, so every expert is first
/// augmented (eq. 16) to the largest layer sizes and to the union of the
/// experts' inputs, with zero weights: each computes exactly what it did
/// in stage 1. MoE blends actions, so experts keep their shapes and inputs.
pub fn synthesise(experts: Vec<ExpertPolicy>, config: &SynthesisConfig, rng: &mut Rng) -> Result<PolicyNet, SacError> {
    let n = match config.kind {
        ActorKind::Mela { experts } | ActorKind::Moe { experts, .. } => experts,
        ActorKind::Mlp => return Err(config_error("sac.actor.kind", "mlp", "stage 2 needs `mela` or `moe`")),
    };
    if n != experts.len() {
        return Err(config_error(
            "sac.actor.experts",
            n,
            &format!("the pipeline has {} stage-1 experts", experts.len()),
        ));
    }
    let outputs: Vec<usize> = experts.iter().map(|e| *e.net.config().sizes.last().unwrap_or(&0)).collect();
    if let Some(i) = outputs.iter().position(|&o| o != outputs[0]) {
        return Err(SacError::Env(format!(
            "expert `{}` has {} outputs, expert `{}` {}: stage 2 needs one action space",
            experts[i].name, outputs[i], experts[0].name, outputs[0]
        )));
    }
    for e in &experts {
        if let Some(&c) = e.inputs.iter().find(|&&c| c >= config.obs_dim) {
            return Err(SacError::Env(format!(
                "expert `{}` reads column {c}, but the stage-2 observation has {}",
                e.name, config.obs_dim
            )));
        }
    }
    let mut sizes = vec![experts.len()];
    sizes.splice(0..0, [config.gate_inputs.len()].into_iter().chain(config.gate_hidden.iter().copied()));
    let gate_mlp = Mlp::new(
        MlpConfig { sizes, hidden: Activation::Relu, output: Activation::Identity, norm: Default::default() },
        rng,
    )?;
    let gate = BehaviourNet::new(gate_mlp, config.gate_inputs.clone(), config.obs_dim)?;
    Ok(match config.kind {
        ActorKind::Moe { blend, .. } => {
            let inputs = experts.iter().map(|e| e.inputs.clone()).collect();
            let nets = experts.into_iter().map(|e| e.net).collect();
            PolicyNet::Moe(MoeNet::from_parts(config.obs_dim, gate, nets, inputs)?.with_blend(blend)?)
        }
        _ => {
            let (nets, inputs) = augment_to_common_shape(&experts)?;
            PolicyNet::Mela(MelaNet::from_parts(config.obs_dim, gate, nets, inputs)?)
        }
    })
}

/// Every expert grown to the per-layer maximum of the sizes and to the
/// union of the inputs (ascending columns), all reading that union.
fn augment_to_common_shape(experts: &[ExpertPolicy]) -> Result<(Vec<Mlp>, Vec<Vec<usize>>), SacError> {
    let depth = experts[0].net.config().sizes.len();
    if let Some(e) = experts.iter().find(|e| e.net.config().sizes.len() != depth) {
        return Err(SacError::Env(format!(
            "expert `{}` has {} layers, expert `{}` {}: augmentation keeps the depth",
            e.name,
            e.net.config().sizes.len() - 1,
            experts[0].name,
            depth - 1
        )));
    }
    let mut union: Vec<usize> = experts.iter().flat_map(|e| e.inputs.iter().copied()).collect();
    union.sort_unstable();
    union.dedup();
    let mut sizes: Vec<usize> =
        (0..depth).map(|l| experts.iter().map(|e| e.net.config().sizes[l]).max().unwrap_or(0)).collect();
    sizes[0] = union.len();
    let nets = experts
        .iter()
        .map(|e| {
            let spec = AugmentSpec { sizes: sizes.clone(), old_inputs: e.inputs.clone(), new_inputs: union.clone() };
            e.net.augment(&spec).map_err(|err| SacError::Env(format!("augmenting expert `{}`: {err}", e.name)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((nets, vec![union; experts.len()]))
}

#[cfg(test)]
pub(crate) mod tests {
    use mes_nn::{MlpWorkspace, MoeBlend, MoeWorkspace, seeded_rng, uniform};

    use super::*;
    use crate::policy::{PolicyWorkspace, forward_one};

    pub(crate) fn expert(name: &str, inputs: Vec<usize>, hidden: usize, seed: u64) -> ExpertPolicy {
        let config = MlpConfig {
            sizes: vec![inputs.len(), hidden, hidden, 4],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        };
        ExpertPolicy { name: name.into(), net: Mlp::new(config, &mut seeded_rng(seed)).unwrap(), inputs }
    }

    fn config(kind: ActorKind) -> SynthesisConfig {
        SynthesisConfig { kind, obs_dim: 7, gate_inputs: vec![0, 6], gate_hidden: vec![8] }
    }

    fn expert_output(e: &ExpertPolicy, obs: &[f32]) -> Vec<f32> {
        let x: Vec<f32> = e.inputs.iter().map(|&c| obs[c]).collect();
        let mut out = vec![0.0; 4];
        e.net.forward_into(&x, &mut MlpWorkspace::new(e.net.config()), &mut out);
        out
    }

    /// With one expert the gate's weight is 1, so stage 2 starts out as
    /// exactly the stage-1 expert: augmentation and column mapping keep it.
    #[test]
    fn a_single_expert_in_mela_acts_as_it_did_in_stage_one() {
        let e = expert("trot", vec![5, 1, 3], 6, 1);
        let actor = synthesise(vec![e.clone()], &config(ActorKind::Mela { experts: 1 }), &mut seeded_rng(2)).unwrap();
        let mut ws = PolicyWorkspace::new(&actor);
        let mut rng = seeded_rng(3);
        for _ in 0..20 {
            let obs: Vec<f32> = uniform::<f32>(1, 7, -2.0, 2.0, &mut rng).into_vec();
            let mut out = vec![0.0; 4];
            forward_one(&actor, &obs, &mut ws, &mut out);
            let want = expert_output(&e, &obs);
            let err = out.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(err < 1e-5, "{out:?} vs {want:?}");
        }
    }

    /// MoE keeps each expert's own inputs and shape: the action is the
    /// gate-weighted sum of what each expert computes on its own columns.
    #[test]
    fn moe_of_two_experts_blends_what_each_computes_on_its_own_inputs() {
        let (a, b) = (expert("a", vec![0, 2], 5, 4), expert("b", vec![6, 4, 1], 9, 5));
        let actor = synthesise(
            vec![a.clone(), b.clone()],
            &config(ActorKind::Moe { experts: 2, blend: MoeBlend::Outputs }),
            &mut seeded_rng(6),
        )
        .unwrap();
        let PolicyNet::Moe(moe) = &actor else { panic!("a MoE actor") };
        let mut ws = MoeWorkspace::new(moe);
        let obs = [0.3, -1.0, 0.5, 2.0, -0.2, 1.1, 0.7];
        let mut out = vec![0.0; 4];
        moe.forward_into(&obs, &mut ws, &mut out);
        let alpha = ws.alpha();
        let (ya, yb) = (expert_output(&a, &obs), expert_output(&b, &obs));
        for j in 0..4 {
            let want = alpha[0] * ya[j] + alpha[1] * yb[j];
            assert!((out[j] - want).abs() < 1e-5, "action {j}: {} vs {want}", out[j]);
        }
    }

    #[test]
    fn mela_experts_are_grown_to_one_shape_over_the_union_of_inputs() {
        let experts = vec![expert("a", vec![0, 2], 5, 4), expert("b", vec![6, 4, 2], 9, 5)];
        let actor = synthesise(experts, &config(ActorKind::Mela { experts: 2 }), &mut seeded_rng(6)).unwrap();
        let PolicyNet::Mela(mela) = &actor else { panic!("a MELA actor") };
        assert!(mela.experts().iter().all(|e| e.config().sizes == vec![4, 9, 9, 4]));
        assert!(mela.expert_inputs().iter().all(|i| i == &vec![0, 2, 4, 6]));
    }

    #[test]
    fn an_agent_takes_a_synthesised_actor_only_of_its_kind_and_before_training() {
        use crate::{Sac, SacConfig};
        let e = expert("a", vec![0, 1, 2, 3, 4, 5, 6], 6, 1);
        let mela = synthesise(vec![e], &config(ActorKind::Mela { experts: 1 }), &mut seeded_rng(2)).unwrap();
        let sac_config = |actor| SacConfig { actor, hidden: vec![8], batch_size: 4, ..SacConfig::default() };
        let mut plain = Sac::new(sac_config(ActorKind::Mlp), 7, 2, &mut seeded_rng(0)).unwrap();
        let err = plain.set_actor(mela.clone()).unwrap_err().to_string();
        assert!(err.contains("sac.actor") && err.contains("mela"), "{err}");
        let mut sac = Sac::new(sac_config(ActorKind::Mela { experts: 1 }), 7, 2, &mut seeded_rng(0)).unwrap();
        sac.set_actor(mela.clone()).unwrap();
        assert_eq!(sac.actor(), &mela);
        let mut rng = seeded_rng(1);
        let batch = random_batch(&mut rng);
        sac.update(&batch, &mut rng).unwrap();
        let err = sac.set_actor(mela).unwrap_err().to_string();
        assert!(err.contains("before training"), "{err}");
    }

    /// `sac.freeze_experts`: updates move the gate only, in both variants.
    #[test]
    fn frozen_experts_keep_their_weights_while_the_gate_learns() {
        use crate::{SacConfig, Variant};
        for variant in [Variant::ValueNet, Variant::TwinQ] {
            let (before, after) =
                mela_after_updates(SacConfig { variant, freeze_experts: true, ..SacConfig::default() }, 3);
            let (PolicyNet::Mela(after), PolicyNet::Mela(before)) = (&after, &before) else { panic!("MELA") };
            assert_eq!(after.experts(), before.experts(), "{variant:?}: experts frozen");
            assert_ne!(after.gate(), before.gate(), "{variant:?}: the gate learns");
        }
    }

    /// `sac.gate_first_updates`: the first actor updates after the critics'
    /// warm-up move the gate only; the next ones move the experts too.
    #[test]
    fn the_gate_learns_alone_for_its_first_updates_then_with_the_experts() {
        use crate::{SacConfig, Variant};
        for variant in [Variant::ValueNet, Variant::TwinQ, Variant::CrossQ] {
            let sac = SacConfig { variant, critic_warmup_updates: 2, gate_first_updates: 3, ..SacConfig::default() };
            let (before, during) = mela_after_updates(sac.clone(), 5);
            let (PolicyNet::Mela(during), PolicyNet::Mela(before)) = (&during, &before) else { panic!("MELA") };
            assert_eq!(during.experts(), before.experts(), "{variant:?}: experts still frozen after 2 + 3 updates");
            assert_ne!(during.gate(), before.gate(), "{variant:?}: the gate learns");
            let (_, after) = mela_after_updates(sac, 6);
            let PolicyNet::Mela(after) = &after else { panic!("MELA") };
            assert_ne!(after.experts(), before.experts(), "{variant:?}: the 4th actor update moves the experts");
        }
    }

    /// `sac.expert_anchor`: the same updates move the experts less from
    /// their stage-1 weights with the pull than without.
    #[test]
    fn anchored_experts_stay_closer_to_their_stage_one_weights() {
        use mes_nn::Module;
        let drift = |expert_anchor: f64| {
            let (before, after) = mela_after_updates(crate::SacConfig { expert_anchor, ..Default::default() }, 20);
            let (PolicyNet::Mela(after), PolicyNet::Mela(before)) = (&after, &before) else { panic!("MELA") };
            let params = |n: &MelaNet| {
                n.experts().iter().flat_map(|e| e.params()).flat_map(|t| t.data().to_vec()).collect::<Vec<_>>()
            };
            params(after).iter().zip(params(before)).map(|(p, q)| f64::from(p - q).powi(2)).sum::<f64>()
        };
        let (free, anchored) = (drift(0.0), drift(1000.0));
        assert!(free > 0.0 && anchored < 0.5 * free, "free {free}, anchored {anchored}");
    }

    /// A MELA actor of two small experts before and after `updates` SAC
    /// updates on random batches under `sac` (its actor kind and sizes set here).
    fn mela_after_updates(sac: crate::SacConfig, updates: usize) -> (PolicyNet, PolicyNet) {
        let experts = vec![expert("a", vec![0, 1, 2], 6, 1), expert("b", vec![3, 4, 5, 6], 6, 2)];
        let mela = synthesise(experts, &config(ActorKind::Mela { experts: 2 }), &mut seeded_rng(2)).unwrap();
        let sac_config =
            crate::SacConfig { actor: ActorKind::Mela { experts: 2 }, hidden: vec![8], batch_size: 4, ..sac };
        let mut agent = crate::Sac::new(sac_config, 7, 2, &mut seeded_rng(0)).unwrap();
        agent.set_actor(mela.clone()).unwrap();
        let mut rng = seeded_rng(1);
        for _ in 0..updates {
            agent.update(&random_batch(&mut rng), &mut rng).unwrap();
        }
        (mela, agent.actor().clone())
    }

    /// A batch of 4 random transitions of the 7-wide observation, 2 actions.
    fn random_batch(rng: &mut mes_nn::Rng) -> crate::Batch {
        crate::Batch {
            obs: uniform(4, 7, -1.0, 1.0, rng),
            act: uniform(4, 2, -1.0, 1.0, rng),
            reward: uniform(4, 1, -1.0, 1.0, rng),
            next_obs: uniform(4, 7, -1.0, 1.0, rng),
            done: mes_nn::Tensor::zeros(4, 1),
            joint_pos: mes_nn::Tensor::zeros(4, 0),
        }
    }

    #[test]
    fn mismatched_experts_and_configs_are_errors_that_say_what() {
        let two = || vec![expert("a", vec![0], 5, 1), expert("b", vec![1], 5, 2)];
        let err =
            synthesise(two(), &config(ActorKind::Mela { experts: 3 }), &mut seeded_rng(0)).unwrap_err().to_string();
        assert!(err.contains("sac.actor.experts") && err.contains('2'), "{err}");
        let err = synthesise(two(), &config(ActorKind::Mlp), &mut seeded_rng(0)).unwrap_err().to_string();
        assert!(err.contains("mela"), "{err}");
        let far = vec![expert("far", vec![9], 5, 1)];
        let err = synthesise(far, &config(ActorKind::Mela { experts: 1 }), &mut seeded_rng(0)).unwrap_err().to_string();
        assert!(err.contains("far") && err.contains('9'), "{err}");
    }
}
