//! Criterion benches of the dual-arm cell (group `dual_arm_step`), one thread.
//!
//! - `policy_step_t1`: one 25 Hz step of the cooperative env: IK for both
//!   arms, 16 PD ticks at 400 Hz, contacts, measurement, reward,
//!   observation. The arms follow slow sinusoidal pose offsets, the pusher
//!   resting on the box.
//! - `physics_t1`: one 400 Hz rapier step of the cell (two 7-DoF multibody
//!   arms, fingers, box, table, wall), torques held.
//! - `ik_t1`: one damped-least-squares solve of the grasp arm for a target
//!   1 cm from its last solution (what a policy step asks of IK).
//!
//! Envs are reset every 10 simulated seconds outside the timed region.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use mes_env::Env;
use mes_sim::dual_arm::{
    ArmModel, CellConfig, DualArmConfig, DualArmEnv, DualArmTask, IkConfig, SensorNoise, Side, ready_cell,
};

const RESET_EVERY: u64 = 250;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

fn action(k: u64) -> [f32; 14] {
    let s = (k as f32 * 0.1).sin();
    let mut a = [0.0; 14];
    // The pusher presses towards the wall; the hand sways 3 cm.
    a[1] = 0.3;
    a[6] = 0.2 * s;
    a[8] = 0.2 * s;
    a
}

fn dual_arm_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("dual_arm_step");
    let mut config = DualArmConfig::new(DualArmTask::Cooperative, root());
    config.episode_s = 100.0;
    config.randomisation_scale = 0.0;
    config.noise = SensorNoise::none();
    let mut env = DualArmEnv::new(config).unwrap();
    g.bench_function("policy_step_t1", |b| {
        b.iter_custom(|n| {
            let mut total = Duration::ZERO;
            for i in 0..n {
                if i % RESET_EVERY == 0 {
                    env.reset(Some(0));
                }
                let a = action(i);
                let start = Instant::now();
                black_box(env.step(black_box(&a)));
                total += start.elapsed();
            }
            total
        })
    });
    let pre = ArmModel::load(root().join("assets/dual_arm/panda_pregrasp.urdf")).unwrap();
    let grasp = ArmModel::load(root().join("assets/dual_arm/panda_grasp.urdf")).unwrap();
    g.bench_function("physics_t1", |b| {
        b.iter_custom(|n| {
            let mut total = Duration::ZERO;
            let mut done = 0;
            while done < n {
                let (mut cell, _) = ready_cell(&pre, &grasp, &CellConfig::default()).unwrap();
                let mut tau = [0.0; 9];
                tau[1] = 2.0;
                cell.apply(Side::Grasp, &tau);
                let k = (n - done).min(RESET_EVERY * 16);
                let start = Instant::now();
                for _ in 0..k {
                    cell.step();
                }
                total += start.elapsed();
                done += k;
            }
            total
        })
    });
    let mut ik = IkConfig::default();
    (ik.rest_gain, ik.max_iterations) = (0.2, 50);
    let q0 = grasp.ready();
    let start = grasp.forward(&q0);
    g.bench_function("ik_t1", |b| {
        let mut k = 0u64;
        b.iter(|| {
            k += 1;
            let mut target = start;
            target.translation.vector.x += 0.01 * ((k % 7) as f64 / 7.0 - 0.5);
            target.translation.vector.z += 0.01;
            black_box(grasp.inverse(black_box(&target), &q0, &ik))
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(Duration::from_secs(4));
    targets = dual_arm_step
}
criterion_main!(benches);
