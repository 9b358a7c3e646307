//! Criterion benches of mes-pd. Group and id names are fixed so results
//! compare over time (see docs/PERFORMANCE.md).
//!
//! The loop is the paper's (25 Hz policy, 400 Hz PD, first-order state
//! filters, second-order action filter) on 12 joints; the plant is a trivial
//! in-bench set of unit inertias, so the numbers are the loop's own cost.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mes_pd::{JointConfig, JointLimits, LoopConfig, MultiRateLoop, PdGains, Plant};

const DT: f64 = 1.0 / 400.0;

/// Twelve 0.05 kg m^2 inertias, semi-implicit Euler.
struct Inertias {
    q: [f64; 12],
    qdot: [f64; 12],
    tau: [f64; 12],
}

impl Plant for Inertias {
    fn read(&mut self, q: &mut [f64], qdot: &mut [f64]) {
        q.copy_from_slice(&self.q);
        qdot.copy_from_slice(&self.qdot);
    }

    fn apply(&mut self, tau: &[f64]) {
        self.tau.copy_from_slice(tau);
    }

    fn step(&mut self) {
        for i in 0..12 {
            self.qdot[i] += self.tau[i] / 0.05 * DT;
            self.q[i] += self.qdot[i] * DT;
        }
    }
}

fn setup() -> (MultiRateLoop, Inertias, [f64; 12]) {
    let joints: Vec<JointConfig> = (0..12)
        .map(|i| JointConfig {
            name: format!("j{i}"),
            gains: PdGains { kp: 80.0, kd: 2.0 },
            limits: JointLimits { q_min: -2.0, q_max: 2.0, tau_max: 40.0, rate_max: 10.0 },
        })
        .collect();
    let mut pd = MultiRateLoop::new(&LoopConfig::paper(), &joints).unwrap();
    let mut plant = Inertias { q: [0.1; 12], qdot: [0.0; 12], tau: [0.0; 12] };
    pd.reset(&mut plant);
    let action: [f64; 12] = std::array::from_fn(|i| 0.3 * (i as f64 - 5.5) / 5.5);
    pd.set_action(&action).unwrap();
    (pd, plant, action)
}

fn pd_tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("pd_tick");
    let (mut pd, mut plant, _) = setup();
    group.bench_function("j12", |b| b.iter(|| pd.tick(black_box(&mut plant))));
    group.finish();
}

fn policy_period(c: &mut Criterion) {
    let mut group = c.benchmark_group("policy_period");
    let (mut pd, mut plant, action) = setup();
    group.bench_function("j12_16ticks", |b| {
        b.iter(|| pd.policy_step(black_box(&mut plant), black_box(&action)).unwrap())
    });
    group.finish();
}

criterion_group!(benches, pd_tick, policy_period);
criterion_main!(benches);
