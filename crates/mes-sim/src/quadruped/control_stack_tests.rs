//! The control stack replays env episodes: the same observations at every
//! policy step and the same torques at every tick, bit for bit.

use std::path::PathBuf;
use std::sync::Arc;

use mes_env::Env;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::tasks::{GaitRecovery, Trot};
use super::*;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn envs() -> Vec<(&'static str, QuadrupedEnv)> {
    let reward = |f: &str| root().join("configs/rewards").join(f);
    let reference = Arc::new(Reference::load(&root().join("assets/quadruped/trot_reference.csv")).unwrap());
    let trot = Trot::new(&reward("locomotion.toml"), reference).unwrap();
    let recovery = GaitRecovery::new(&reward("gait_recovery.toml")).unwrap();
    // Every catalogue variable observed, training randomisation.
    let config = QuadrupedConfig {
        randomisation: RandomisationConfig { preset: "training".into(), ..RandomisationConfig::default() },
        ..QuadrupedConfig::default()
    };
    vec![
        ("trot", QuadrupedEnv::new(config.clone(), Box::new(trot)).unwrap()),
        ("gait_recovery", QuadrupedEnv::new(config, Box::new(recovery)).unwrap()),
    ]
}

#[test]
fn a_recorded_env_episode_replays_through_the_stack_to_the_same_torques() {
    for (name, mut env) in envs() {
        env.record_ticks(true);
        let mut obs = vec![env.reset(Some(3))];
        let (start_s, start_action) = (env.measurement().time_s, env.measurement().action);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut actions = Vec::new();
        for _ in 0..40 {
            // Smooth random actions about the nominal stance.
            let a: Vec<f32> = (0..12).map(|_| rng.random_range(-0.4f32..0.4)).collect();
            let st = env.step(&a);
            actions.push(a);
            obs.push(st.obs);
            if st.terminated || st.truncated {
                break;
            }
        }
        let ticks = env.recorded_ticks().to_vec();
        let mut stack = ControlStack::of(&env).unwrap();
        assert_eq!(ticks.len(), actions.len() * stack.ticks_per_step(), "{name}");
        assert_eq!(stack.obs_dim(), obs[0].len());
        stack.reset_to(&ticks[0].input, start_s, start_action);
        let mut step = 0;
        for (j, t) in ticks.iter().enumerate() {
            let tau = *stack.tick(&t.input, |o, a| {
                assert_eq!(o, &obs[step][..], "{name}: observation of step {step}");
                for (x, &y) in a.iter_mut().zip(&actions[step]) {
                    *x = y as f64;
                }
                step += 1;
            });
            assert_eq!(tau, t.tau, "{name}: torques of tick {j}");
        }
        assert_eq!(step, actions.len());
        assert!(ticks.iter().any(|t| t.tau.iter().any(|&x| x.abs() > 1.0)), "{name}: the torques move the robot");
    }
}

#[test]
fn recording_is_off_by_default_and_cleared_at_each_reset() {
    let (_, mut env) = envs().remove(0);
    env.reset(Some(1));
    env.step(&[0.0; 12]);
    assert!(env.recorded_ticks().is_empty());
    env.record_ticks(true);
    env.reset(Some(1));
    env.step(&[0.0; 12]);
    env.step(&[0.0; 12]);
    assert_eq!(env.recorded_ticks().len(), 32);
    env.reset(Some(2));
    assert!(env.recorded_ticks().is_empty());
}
