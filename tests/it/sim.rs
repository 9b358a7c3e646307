//! The simulated quadruped across crates: mes-env's vector env steps
//! mes-sim worlds in parallel, and their stepping matches one at a time.

use std::path::PathBuf;

use mes_env::{Env, VecEnv};
use mes_sim::tasks::Stand;
use mes_sim::{QuadrupedConfig, QuadrupedEnv};

fn env() -> QuadrupedEnv {
    let reward = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/rewards/stand.toml");
    let mut config = QuadrupedConfig::default();
    config.randomisation.preset = "training".into();
    QuadrupedEnv::new(config, Box::new(Stand::new(&reward, 0.1).unwrap())).unwrap()
}

#[test]
fn a_vector_env_of_quadrupeds_steps_like_each_alone() {
    let mut vec = VecEnv::from_fn(3, |_| env()).unwrap();
    let mut alone: Vec<QuadrupedEnv> = (0..3).map(|_| env()).collect();
    let first = vec.reset_all(Some(7));
    for (i, e) in alone.iter_mut().enumerate() {
        assert_eq!(e.reset(Some(7 + i as u64)), first[i], "env {i} seeds as seed + i");
    }
    for k in 0..20 {
        let actions: Vec<Vec<f32>> =
            (0..3).map(|i| (0..12).map(|j| ((k + i + j) as f32 * 0.3).sin() * 0.4).collect()).collect();
        let steps = vec.step_all(&actions);
        for (i, e) in alone.iter_mut().enumerate() {
            assert_eq!(e.step(&actions[i]), steps[i], "env {i}, step {k}");
        }
    }
}
