//! The baseline trot for 20 s under chosen solver settings: joint-velocity
//! jitter (mean norm over the 12 joints of raw minus 10 Hz-filtered velocity)
//! and the largest joint-anchor separation (`docs/PERFORMANCE.md`).
//! Environment: `SUB` substeps, `PGS` PGS iterations, `MB` (set: multibody).

use std::path::PathBuf;

use mes_env::Env;
use mes_sim::tasks::Stand;
use mes_sim::{BaselineTrot, JointModel, QuadrupedConfig, QuadrupedEnv, TrotConfig};

fn var(name: &str) -> Option<usize> {
    std::env::var(name).ok().map(|v| v.parse().unwrap_or_else(|_| panic!("{name}={v}: not a number")))
}

fn main() {
    let reward = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/stand.toml");
    let mut config = QuadrupedConfig::default();
    config.episode_s = 30.0;
    config.physics.substeps = var("SUB").unwrap_or(config.physics.substeps);
    config.physics.pgs_iterations = var("PGS").unwrap_or(config.physics.pgs_iterations);
    if std::env::var("MB").is_ok() {
        config.physics.joint_model = JointModel::Multibody;
    }
    let mut env = QuadrupedEnv::new(config, Box::new(Stand::new(&reward, 0.0).expect("stand reward"))).expect("env");
    let mut trot = BaselineTrot::new(env.model(), TrotConfig::default()).expect("trot");
    env.reset(Some(0));
    let (mut jitter, mut n, mut drift) = (0.0, 0.0, 0.0f64);
    let (mut q, mut qdot) = ([0.0; 12], [0.0; 12]);
    for k in 0..500 {
        let action = trot.act(&env);
        env.step(&action);
        if k < 50 {
            continue;
        }
        env.world().joint_state(&mut q, &mut qdot);
        let filtered = env.measurement().qdot;
        jitter += qdot.iter().zip(&filtered).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
        n += 1.0;
        for j in env.model().joints() {
            let (parent, child) = (env.world().link_pose(j.parent_link), env.world().link_pose(j.child_link));
            drift = drift.max(((parent * j.origin).translation - child.translation).length() as f64);
        }
    }
    let m = env.measurement();
    println!(
        "jitter {:.2} rad/s, max anchor drift {:.2e} m, forward velocity {:.3} m/s",
        jitter / n,
        drift,
        m.base_pos[0] / m.time_s
    );
}
