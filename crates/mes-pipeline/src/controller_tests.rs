//! The controller gives a rapier episode's torques from its measurements.

use mes_env::Env;
use mes_sac::{PolicyWorkspace, forward_one, scale_action};

use super::*;
use crate::workspace_root;

/// Runs `dir`'s policy in its own env as evaluation does, recording every
/// tick, then replays the measurements through a [`Controller`].
fn replay(dir: &str, seed: u64, steps: usize) {
    let dir = workspace_root().join(dir);
    let (actor, config, _) = load_policy(&dir).unwrap();
    let mut env = config.env.quadruped().unwrap();
    env.record_ticks(true);
    let mut obs = env.reset(Some(seed));
    let (start_s, start_action) = (env.measurement().time_s, env.measurement().action);
    let mut ws = PolicyWorkspace::new(&actor);
    let (mut raw, mut a, mut env_a) = (vec![0.0f32; 24], vec![0.0f32; 12], vec![0.0f32; 12]);
    let mut taken = 0;
    for _ in 0..steps {
        forward_one(&actor, &obs, &mut ws, &mut raw);
        for j in 0..12 {
            a[j] = raw[j].tanh();
        }
        scale_action(&a, env.action_space().low(), env.action_space().high(), &mut env_a);
        let st = env.step(&env_a);
        taken += 1;
        if st.terminated || st.truncated || st.info.unstable {
            break;
        }
        obs = st.obs;
    }
    let ticks = env.recorded_ticks().to_vec();
    let mut c = Controller::load(&dir).unwrap();
    assert_eq!(ticks.len(), taken * c.ticks_per_step());
    c.set_start_time(start_s);
    c.set_torque_limits(&env.dynamics().torque_limit).unwrap();
    c.reset_to(&ticks[0].input, start_action);
    for (j, t) in ticks.iter().enumerate() {
        assert_eq!(*c.tick(&t.input), t.tau, "{}: tick {j}", dir.display());
    }
}

#[test]
fn a_shipped_experts_rapier_episode_replays_to_the_same_torques() {
    replay("assets/experts/trot_rl", 5, 50);
    replay("assets/experts/gait_recovery", 2, 50);
}

#[test]
fn the_shipped_mes_policy_runs_as_a_controller() {
    replay("assets/policies/robust_mela", 1, 30);
    let c = Controller::load(&workspace_root().join("assets/policies/robust_mela")).unwrap();
    assert_eq!(c.joint_names().len(), 12);
    assert_eq!(c.observation_names().len(), c.observation().len());
    assert!(c.observation_names().iter().any(|n| n == "base_height"), "{:?}", c.observation_names());
}

#[test]
fn a_policy_that_is_not_a_quadrupeds_is_refused_by_name() {
    let err = Controller::load(&workspace_root().join("assets/experts/grasp_standoff")).unwrap_err().to_string();
    assert!(err.contains("env.name") && err.contains("dual_arm"), "{err}");
    let mut c = Controller::load(&workspace_root().join("assets/experts/trot_rl")).unwrap();
    let mut limits = [40.0; 12];
    limits[3] = -1.0;
    let err = c.set_torque_limits(&limits).unwrap_err().to_string();
    assert!(err.contains("tau_max") && err.contains("-1"), "{err}");
    let err = Controller::load(&workspace_root().join("configs")).unwrap_err().to_string();
    assert!(err.contains("configs") && err.contains("shipped expert"), "{err}");
}
