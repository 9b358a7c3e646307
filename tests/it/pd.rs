//! mes-pd's multi-rate loop on small simulated plants: it tracks a step
//! target end to end, and a tick does not allocate.

use mes_pd::{JointConfig, JointLimits, LoopConfig, MultiRateLoop, PdGains, Plant};

use crate::alloc::allocations_during;

const PD_HZ: f64 = 400.0;

/// Rigid pendulums on revolute joints, `I qddot = tau - m g l sin(q) - b qdot`,
/// integrated by semi-implicit Euler at the PD rate. `m g l = 0` makes each a
/// pure inertia.
struct Pendulums {
    inertia: f64,
    mgl: f64,
    friction: f64,
    q: Vec<f64>,
    qdot: Vec<f64>,
    tau: Vec<f64>,
    max_abs_tau: f64,
}

impl Pendulums {
    fn new(n: usize, inertia: f64, mgl: f64) -> Self {
        Self { inertia, mgl, friction: 0.01, q: vec![0.0; n], qdot: vec![0.0; n], tau: vec![0.0; n], max_abs_tau: 0.0 }
    }
}

impl Plant for Pendulums {
    fn read(&mut self, q: &mut [f64], qdot: &mut [f64]) {
        q.copy_from_slice(&self.q);
        qdot.copy_from_slice(&self.qdot);
    }

    fn apply(&mut self, tau: &[f64]) {
        self.tau.copy_from_slice(tau);
        self.max_abs_tau = tau.iter().fold(self.max_abs_tau, |m, t| m.max(t.abs()));
    }

    fn step(&mut self) {
        let dt = 1.0 / PD_HZ;
        for i in 0..self.q.len() {
            let qddot = (self.tau[i] - self.mgl * self.q[i].sin() - self.friction * self.qdot[i]) / self.inertia;
            self.qdot[i] += qddot * dt;
            self.q[i] += self.qdot[i] * dt;
        }
    }
}

fn joints(n: usize, kp: f64, kd: f64, tau_max: f64) -> Vec<JointConfig> {
    (0..n)
        .map(|i| JointConfig {
            name: format!("j{i}"),
            gains: PdGains { kp, kd },
            limits: JointLimits { q_min: -1.5, q_max: 1.5, tau_max, rate_max: 8.0 },
        })
        .collect()
}

#[test]
fn the_loop_tracks_a_step_on_an_inertia() {
    // 0.05 kg m^2 at kp 40, kd 2.8: natural frequency 28 rad/s, damping ratio 1.
    let mut plant = Pendulums::new(1, 0.05, 0.0);
    let mut pd = MultiRateLoop::new(&LoopConfig::paper(), &joints(1, 40.0, 2.8, 40.0)).unwrap();
    pd.reset(&mut plant);
    // One second of policy steps (25 x 16 ticks) holding a 0.5 rad target.
    pd.set_action(&[0.5]).unwrap();
    let (mut peak, mut max_rate, mut previous_target) = (f64::MIN, 0.0f64, 0.0);
    for _ in 0..25 * pd.ticks_per_policy_step() {
        pd.tick(&mut plant);
        peak = peak.max(plant.q[0]);
        max_rate = max_rate.max((pd.targets()[0] - previous_target).abs() * PD_HZ);
        previous_target = pd.targets()[0];
    }
    assert!((plant.q[0] - 0.5).abs() < 5e-3, "settled at {} rad", plant.q[0]);
    assert!(plant.qdot[0].abs() < 0.05, "still moving at {} rad/s", plant.qdot[0]);
    assert!(peak < 0.525, "overshoot to {peak} rad");
    assert!(max_rate <= 8.0 + 1e-9, "the target moved at {max_rate} rad/s, past the 8 rad/s limit");
    let (q_obs, _) = pd.observation();
    assert!((q_obs[0] - plant.q[0]).abs() < 5e-3, "the state filter follows the plant");
    // The same step through policy_step: the next second holds the pose.
    for _ in 0..25 {
        pd.policy_step(&mut plant, &[0.5]).unwrap();
    }
    assert!((plant.q[0] - 0.5).abs() < 1e-3, "{}", plant.q[0]);
}

#[test]
fn the_loop_holds_a_pendulum_with_the_pd_static_error() {
    // Static balance of eq. 1 against gravity: kp (q_d - q) = mgl sin(q).
    let (kp, mgl, target) = (60.0, 2.0, 0.8);
    let mut plant = Pendulums::new(2, 0.05, mgl);
    let mut pd = MultiRateLoop::new(&LoopConfig::paper(), &joints(2, kp, 1.5, 40.0)).unwrap();
    pd.reset(&mut plant);
    for _ in 0..50 {
        pd.policy_step(&mut plant, &[target, -target]).unwrap();
    }
    let mut q = target;
    for _ in 0..100 {
        q = target - mgl * q.sin() / kp;
    }
    assert!((plant.q[0] - q).abs() < 1e-3, "{} vs static balance {q}", plant.q[0]);
    assert!((plant.q[1] + q).abs() < 1e-3, "{} vs static balance {}", plant.q[1], -q);
}

#[test]
fn torques_never_exceed_the_limit() {
    let mut plant = Pendulums::new(1, 0.05, 0.0);
    let mut pd = MultiRateLoop::new(&LoopConfig::paper(), &joints(1, 200.0, 3.0, 5.0)).unwrap();
    pd.reset(&mut plant);
    for _ in 0..25 {
        pd.policy_step(&mut plant, &[1.2]).unwrap();
    }
    assert!(plant.max_abs_tau <= 5.0, "{}", plant.max_abs_tau);
    assert_eq!(plant.max_abs_tau, 5.0, "a 1.2 rad step at kp 200 saturates");
}

#[test]
fn a_tick_and_a_policy_step_do_not_allocate() {
    let mut plant = Pendulums::new(12, 0.05, 1.0);
    let mut pd = MultiRateLoop::new(&LoopConfig::paper(), &joints(12, 80.0, 2.0, 40.0)).unwrap();
    pd.reset(&mut plant);
    let action = [0.3; 12];
    pd.set_action(&action).unwrap();
    let ticks = allocations_during(|| {
        for _ in 0..100 {
            pd.tick(&mut plant);
        }
    });
    assert_eq!(ticks, 0, "PD ticks allocated");
    let steps = allocations_during(|| {
        for _ in 0..10 {
            pd.policy_step(&mut plant, &action).unwrap();
        }
    });
    assert_eq!(steps, 0, "policy steps allocated");
    assert!(plant.q.iter().all(|q| q.is_finite() && *q > 0.0), "the plant moved towards the target");
}
