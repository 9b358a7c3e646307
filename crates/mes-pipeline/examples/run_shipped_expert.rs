//! Load a shipped expert and run it on the simulated quadruped: the policy
//! acts at 25 Hz, and each of its actions drives 16 ticks of the 400 Hz PD
//! loop (eq. 1) inside `QuadrupedEnv::step`.
//!
//!     cargo run --release --example run_shipped_expert [-- assets/experts/gait_recovery]
//!
//! A checkpoint directory holds `actor.safetensors`, `state.json` (the actor
//! kind) and `config.toml`, the run config it was trained with, which
//! rebuilds its env (task, observation variables, PD gains and filters).

use std::path::PathBuf;
use std::time::Instant;

use mes_env::Env;
use mes_pipeline::{RunConfig, workspace_root};
use mes_sac::{PolicyWorkspace, forward_one, load_actor, scale_action};
use mes_sim::Measurement;
use mes_sim::tasks::is_fallen;

fn main() -> mes_pipeline::Result<()> {
    let dir = std::env::args().nth(1).map_or_else(|| workspace_root().join("assets/experts/trot"), PathBuf::from);
    let (actor, checkpoint) = load_actor(&dir)?;
    let config = RunConfig::load(&checkpoint.join("config.toml"))?;
    // The quadruped env itself (not `config.make_env()`): its measurement
    // gives the base pose; the shipped experts use no `env.select`.
    let mut env = config.env.quadruped()?;
    let control = &env.config().control;
    let (policy_hz, pd_hz) = (control.policy_hz, control.pd_hz);
    println!(
        "{}: {} actor, {} observations -> {} joint targets; policy {policy_hz} Hz, PD {pd_hz} Hz ({} ticks per action)",
        checkpoint.strip_prefix(workspace_root()).unwrap_or(&checkpoint).display(),
        actor.kind(),
        env.observation_space().dim(),
        env.action_space().dim(),
        pd_hz / policy_hz
    );

    // Deterministic action: tanh of the Gaussian's mean, mapped to the
    // action box. `forward_one` writes [mu, log_std] without allocating.
    let space = env.action_space().clone();
    let d = space.dim();
    let mut ws = PolicyWorkspace::new(&actor);
    let (mut raw, mut squashed, mut action) = (vec![0.0f32; 2 * d], vec![0.0f32; d], vec![0.0f32; d]);

    let mut obs = env.reset(Some(7));
    let start = env.measurement().clone();
    report(&start, start.time_s);
    let mut upright_at = (!is_fallen(&start)).then_some(0.0);
    let (mut ret, mut steps, mut policy_s) = (0.0, 0usize, 0.0);
    let wall = Instant::now();
    loop {
        let t = Instant::now();
        forward_one(&actor, &obs, &mut ws, &mut raw);
        policy_s += t.elapsed().as_secs_f64();
        for (a, mu) in squashed.iter_mut().zip(&raw[..d]) {
            *a = mu.tanh();
        }
        scale_action(&squashed, space.low(), space.high(), &mut action);
        let st = env.step(&action); // 16 PD ticks of rapier at 400 Hz
        ret += st.reward;
        steps += 1;
        let m = env.measurement();
        if upright_at.is_none() && !is_fallen(m) {
            upright_at = Some(m.time_s - start.time_s);
        }
        if steps.is_multiple_of(policy_hz as usize * 2) {
            report(m, start.time_s);
        }
        if st.terminated || st.truncated || st.info.unstable {
            break;
        }
        obs = st.obs;
    }
    let m = env.measurement();
    let seconds = m.time_s - start.time_s;
    println!(
        "{steps} steps ({seconds:.1} s simulated in {:.2} s; policy {:.0} us a step): return {ret:.1}, \
         mean forward velocity {:.2} m/s, first upright at {}, {} at the end",
        wall.elapsed().as_secs_f64(),
        1e6 * policy_s / steps as f64,
        (m.base_pos[0] - start.base_pos[0]) / seconds,
        upright_at.map_or("never".into(), |t| format!("{t:.1} s")),
        if is_fallen(m) { "fallen" } else { "upright" }
    );
    Ok(())
}

fn report(m: &Measurement, t0: f64) {
    println!(
        "t = {:4.1} s: x = {:5.2} m, forward velocity {:5.2} m/s, base height {:.2} m, {}",
        m.time_s - t0,
        m.base_pos[0],
        m.lin_vel[0],
        m.base_pos[2],
        if is_fallen(m) { "fallen" } else { "upright" },
    );
}
