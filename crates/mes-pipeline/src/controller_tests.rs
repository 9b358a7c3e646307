//! The controller gives a rapier episode's torques from its measurements.

use super::*;
use crate::workspace_root;

/// Replays a recorded rapier episode of `dir`'s policy through a
/// [`Controller`], tick by tick.
fn replay(dir: &str, seed: u64, steps: usize) {
    let dir = workspace_root().join(dir);
    let rec = record_episode(&dir, seed, steps).unwrap();
    let mut c = Controller::load(&dir).unwrap();
    assert_eq!(rec.ticks.len() % c.ticks_per_step(), 0);
    assert!(rec.ticks.len() >= 10 * c.ticks_per_step(), "{}: {} ticks", dir.display(), rec.ticks.len());
    c.set_start_time(rec.start_time_s);
    c.set_torque_limits(&rec.torque_limit).unwrap();
    c.reset_to(&rec.ticks[0].input, rec.start_action);
    for (j, t) in rec.ticks.iter().enumerate() {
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
