//! Criterion benches of the simulated quadruped (group `quadruped_step`).
//!
//! - `stand_t1`: one 400 Hz physics step with its PD tick (sensor filters
//!   and foot forces included), standing, one thread.
//! - `trot_t1`: the same while the legs step in place (diagonal pairs lift
//!   in turn, 2 Hz).
//! - `policy_step_t1`: one 25 Hz env step: 16 ticks, measurement, reward,
//!   observation.
//! - `policy_step_t2`: two envs stepped at once on two threads (rayon); the
//!   aggregate rate is 2 x 16 physics steps per iteration.
//! - `*_multibody`: the same on reduced-coordinate joints, for the joint
//!   model comparison in docs/PERFORMANCE.md.
//!
//! Worlds are reset every 20 simulated seconds outside the timed region,
//! so every sample sees the same kind of motion.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use mes_env::Env;
use mes_sim::tasks::Stand;
use mes_sim::{JointModel, QuadrupedConfig, QuadrupedEnv};

const RESET_EVERY: u64 = 8000;

fn env(joint_model: JointModel) -> QuadrupedEnv {
    let reward = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/stand.toml");
    let mut config = QuadrupedConfig::default();
    config.physics.joint_model = joint_model;
    config.episode_s = 1e3;
    let mut env = QuadrupedEnv::new(config, Box::new(Stand::new(&reward, 0.0).unwrap())).unwrap();
    fresh(&mut env);
    env
}

/// Reset and let the 1 cm drop settle.
fn fresh(env: &mut QuadrupedEnv) {
    env.reset(Some(0));
    for _ in 0..25 {
        env.step(&[0.0; 12]);
    }
}

/// Stepping in place: knees and hips of one diagonal pair flex while the
/// other pair stands, alternating at 2 Hz.
fn trot_pattern(tick: u64) -> [f64; 12] {
    let phase = (tick as f64 / 400.0 * 2.0 * std::f64::consts::TAU).sin();
    std::array::from_fn(|j| {
        let (leg, joint) = (j / 3, j % 3);
        let pair = if leg == 0 || leg == 3 { 1.0 } else { -1.0 };
        let lift = (pair * phase).max(0.0);
        match joint {
            1 => 0.3 * lift,
            2 => -0.6 * lift,
            _ => 0.0,
        }
    })
}

fn ticks(env: &mut QuadrupedEnv, iters: u64, pattern: fn(u64) -> [f64; 12]) -> Duration {
    let mut total = Duration::ZERO;
    let mut done = 0;
    while done < iters {
        let n = (iters - done).min(RESET_EVERY);
        let start = Instant::now();
        for t in 0..n {
            env.pd_tick(black_box(&pattern(t)));
        }
        total += start.elapsed();
        done += n;
        fresh(env);
    }
    total
}

fn quadruped_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("quadruped_step");
    for (suffix, model) in [("", JointModel::Impulse), ("_multibody", JointModel::Multibody)] {
        let mut e = env(model);
        g.bench_function(format!("stand_t1{suffix}"), |b| b.iter_custom(|n| ticks(&mut e, n, |_| [0.0; 12])));
        let mut e = env(model);
        g.bench_function(format!("trot_t1{suffix}"), |b| b.iter_custom(|n| ticks(&mut e, n, trot_pattern)));
    }
    let mut e = env(JointModel::Impulse);
    g.bench_function("policy_step_t1", |b| {
        b.iter_custom(|n| {
            let mut total = Duration::ZERO;
            for i in 0..n {
                if i % (RESET_EVERY / 16) == 0 {
                    fresh(&mut e);
                }
                let start = Instant::now();
                black_box(e.step(black_box(&[0.0; 12])));
                total += start.elapsed();
            }
            total
        })
    });
    let mut pair = [env(JointModel::Impulse), env(JointModel::Impulse)];
    g.bench_function("policy_step_t2", |b| {
        b.iter_custom(|n| {
            let mut total = Duration::ZERO;
            for i in 0..n {
                if i % (RESET_EVERY / 16) == 0 {
                    pair.iter_mut().for_each(fresh);
                }
                let [a, b] = &mut pair;
                let start = Instant::now();
                rayon::join(|| black_box(a.step(&[0.0; 12])), || black_box(b.step(&[0.0; 12])));
                total += start.elapsed();
            }
            total
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(4));
    targets = quadruped_step
}
criterion_main!(benches);
