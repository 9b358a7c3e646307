//! Wall time per 400 Hz physics step while standing, repeated, for
//! comparing solver settings (`docs/PERFORMANCE.md`); under
//! `valgrind --tool=callgrind` its instruction count is the machine-independent
//! figure. Environment: `SUB` substeps, `PGS` PGS iterations, `MB` (set:
//! multibody joints), `REPS` repetitions of 8000 steps (default 8).

use std::path::PathBuf;
use std::time::Instant;

use mes_env::Env;
use mes_sim::tasks::Stand;
use mes_sim::{JointModel, QuadrupedConfig, QuadrupedEnv};

fn var(name: &str) -> Option<usize> {
    std::env::var(name).ok().map(|v| v.parse().unwrap_or_else(|_| panic!("{name}={v}: not a number")))
}

fn main() {
    let reward = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/stand.toml");
    let mut config = QuadrupedConfig::default();
    config.episode_s = 1e3;
    config.physics.substeps = var("SUB").unwrap_or(config.physics.substeps);
    config.physics.pgs_iterations = var("PGS").unwrap_or(config.physics.pgs_iterations);
    if std::env::var("MB").is_ok() {
        config.physics.joint_model = JointModel::Multibody;
    }
    let mut env = QuadrupedEnv::new(config, Box::new(Stand::new(&reward, 0.0).expect("stand reward"))).expect("env");
    env.reset(Some(0));
    for _ in 0..25 {
        env.step(&[0.0; 12]);
    }
    for rep in 0..var("REPS").unwrap_or(8) {
        let start = Instant::now();
        for _ in 0..8000 {
            env.pd_tick(&[0.0; 12]);
        }
        println!("rep {rep}: {:.2} us per step", start.elapsed().as_secs_f64() / 8000.0 * 1e6);
    }
}
