//! Synthesise one MELA actor (eq. 15) from two saved expert actors, and
//! evaluate it on the robust-locomotion task: get up from a fall, then trot.
//!
//!     cargo run --release --example synthesise_mela
//!
//! Stage 2 of MES without its SAC training (`mes_pipeline::Pipeline` does
//! that, through `Trainer::set_actor`): experts and a behaviour network as
//! one actor, the gate fitted to a fallen/upright switch, then scored.

use mes_env::{Catalogue, Env};
use mes_nn::seeded_rng;
use mes_pipeline::{PipelineError, RunConfig, workspace_root};
use mes_sac::{
    ActorKind, ExpertPolicy, GateFitConfig, PolicyNet, PolicyWorkspace, SynthesisConfig, eval_seed, evaluate_policy,
    fit_gate, forward_one, load_actor, mean_std, synthesise,
};
use mes_sim::QuadrupedEnv;
use mes_sim::tasks::is_fallen;

fn main() -> mes_pipeline::Result<()> {
    let root = workspace_root();
    // The stage-2 env: half its episodes start fallen (prone, supine, side).
    let stage2 = RunConfig::load(&root.join("configs/locomotion/robust_mes.toml"))?;
    let mut env = stage2.env.quadruped()?;
    env.begin_epoch(0);
    let layout = env.layout().clone();

    // Each expert reads its own variables: find their columns in the stage-2 observation.
    let mut experts = Vec::new();
    for name in ["gait_recovery", "trot"] {
        let (actor, checkpoint) = load_actor(&root.join("assets/experts").join(name))?;
        let PolicyNet::Mlp(net) = actor else {
            return Err(PipelineError::Message(format!("{name}: stage-1 experts are plain MLPs")));
        };
        let own_env = RunConfig::load(&checkpoint.join("config.toml"))?.make_env()?;
        let vars: Vec<&str> = own_env.layout().names().collect();
        let inputs = layout.columns(&vars)?;
        println!("expert {name}: MLP {:?}, reads {}", net.config().sizes, vars.join(" "));
        experts.push(ExpertPolicy { name: name.into(), net, inputs });
    }

    // The gate sees whether the robot is up and how it moves (s^B).
    let gate_inputs = layout.columns(&["base_lin_vel", "base_ang_vel", "gravity", "base_height"])?;
    let mela_config = |n| SynthesisConfig {
        kind: ActorKind::Mela { experts: n },
        obs_dim: layout.dim(),
        gate_inputs: gate_inputs.clone(),
        gate_hidden: vec![256, 256],
    };
    // Experts grown to one shape and the union of inputs (eq. 16), zero new weights.
    let mut mela = synthesise(experts.clone(), &mela_config(2), &mut seeded_rng(0))?;
    // A one-expert MELA acts exactly as that expert did: the baselines.
    let alone: Vec<PolicyNet> = experts
        .iter()
        .map(|e| synthesise(vec![e.clone()], &mela_config(1), &mut seeded_rng(0)))
        .collect::<Result<_, _>>()?;

    for (e, actor) in experts.iter().zip(&alone) {
        score(actor, &mut env, &format!("expert {} alone", e.name));
    }
    score(&mela, &mut env, "MELA, fresh gate (blends about half-half)");

    // Label states: which expert should act? A switch runs the gait-recovery
    // expert while the robot is fallen and the trot expert otherwise.
    let (states, labels) = switch_states(&mut env, &alone, 12);
    let mut fit = GateFitConfig::default();
    fit.epochs = 30;
    let (cross_entropy, accuracy) = fit_gate(&mut mela, &states, &labels, &fit, &mut seeded_rng(1))?;
    println!("gate fitted on {} states: cross entropy {cross_entropy:.3}, accuracy {accuracy:.3}", labels.len());
    score(&mela, &mut env, "MELA, fitted gate");

    // For comparison: the shipped MES policy, whose stage 2 also trained with SAC.
    let (shipped, _) = load_actor(&root.join("assets/policies/robust_mela"))?;
    score(&shipped, &mut env, "shipped MES policy (SAC-trained stage 2)");

    let path = std::env::temp_dir().join("mes-example-mela.safetensors");
    mela.save(&path)?;
    println!("MELA actor saved to {} (PolicyNet::load(\"mela\", ..) reads it)", path.display());
    Ok(())
}

/// Mean and spread of the return over the same 8 episodes for every policy
/// (deterministic actions); an episode is 10 s, 250 steps of reward <= 1.
fn score(actor: &PolicyNet, env: &mut QuadrupedEnv, what: &str) {
    let seeds: Vec<u64> = (0..8).map(|i| eval_seed(1, i)).collect();
    let (mean, std) = mean_std(&evaluate_policy(actor, env, &seeds, 10_000));
    println!("{what:<42} return {mean:6.1} +- {std:5.1}");
}

/// The stage-2 observations a fallen/upright switch of the two experts
/// (`alone[0]` gait recovery, `alone[1]` trot) visits, labelled with the
/// expert that acted.
fn switch_states(env: &mut QuadrupedEnv, alone: &[PolicyNet], episodes: u64) -> (Vec<f32>, Vec<usize>) {
    let d = env.action_space().dim();
    let mut workspaces: Vec<PolicyWorkspace> = alone.iter().map(PolicyWorkspace::new).collect();
    let (mut raw, mut states, mut labels) = (vec![0.0f32; 2 * d], Vec::new(), Vec::new());
    for seed in 0..episodes {
        let mut obs = env.reset(Some(1000 + seed));
        loop {
            let pick = if is_fallen(env.measurement()) { 0 } else { 1 };
            forward_one(&alone[pick], &obs, &mut workspaces[pick], &mut raw);
            // The quadruped's action box is [-1, 1]: tanh(mu) needs no scaling.
            let action: Vec<f32> = raw[..d].iter().map(|mu| mu.tanh()).collect();
            states.extend_from_slice(&obs);
            labels.push(pick);
            let st = env.step(&action);
            if st.terminated || st.truncated || st.info.unstable {
                break;
            }
            obs = st.obs;
        }
    }
    (states, labels)
}
