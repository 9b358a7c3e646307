//! Gymnasium's Pendulum-v1, reproduced exactly: the reference env for
//! testing SAC.

use std::f64::consts::PI;
use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{BoxSpace, Catalogue, Env, Info, ObsLayout, Step, TimeLimit};

/// Gravitational acceleration, m/s^2 (gymnasium's default `g = 10`).
pub const GRAVITY: f64 = 10.0;
/// Mass of the point at the end of the rod, kg.
pub const MASS: f64 = 1.0;
/// Length of the rod, m.
pub const LENGTH: f64 = 1.0;
/// Integration time step, s.
pub const DT: f64 = 0.05;
/// Angular speed limit, rad/s; the speed is clipped to `[-8, 8]`.
pub const MAX_SPEED: f64 = 8.0;
/// Torque limit, N m; actions are clipped to `[-2, 2]`.
pub const MAX_TORQUE: f64 = 2.0;
/// Episode length of Pendulum-v1, steps (10 s).
pub const V1_MAX_STEPS: usize = 200;

/// `x` wrapped to `[-pi, pi)`: `((x + pi) mod 2 pi) - pi` with Python's
/// modulo, whose result takes the divisor's sign (`rem_euclid`), not
/// Rust's `%`, which takes the dividend's.
pub fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// An inverted pendulum swing-up: state `(theta, theta_dot)` with
/// `theta = 0` upright, action a torque in `[-2, 2]` N m, observation
/// `(cos theta, sin theta, theta_dot)`.
///
/// Reward `-(angle_normalize(theta)^2 + 0.1 theta_dot^2 + 0.001 u^2)`
/// from the state before the step and the clipped torque, reported in
/// `info.reward_terms` as `angle`, `velocity` and `torque`, which sum to
/// the reward exactly. Physics in f64, observations in f32.
///
/// It never terminates nor truncates; [`Pendulum::v1`] adds the 200-step
/// limit. Starts are uniform in `theta in [-pi, pi)`, `theta_dot in [-1, 1)`
/// from a ChaCha8 generator (seed 0 until the first seeded reset), so
/// starts match gymnasium's law, not its numbers.
#[derive(Clone, Debug)]
pub struct Pendulum {
    theta: f64,
    theta_dot: f64,
    rng: ChaCha8Rng,
    obs_space: BoxSpace,
    action_space: BoxSpace,
    layout: ObsLayout,
    /// Shared names, so that a step costs no string allocation.
    term_names: [Arc<str>; 3],
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Pendulum {
    /// A pendulum upright (`theta = 0`) and at rest; `reset` or
    /// `set_state` it before stepping.
    pub fn new() -> Self {
        let high = [1.0, 1.0, MAX_SPEED as f32];
        Self {
            theta: 0.0,
            theta_dot: 0.0,
            rng: ChaCha8Rng::seed_from_u64(0),
            obs_space: BoxSpace::new(high.map(|h| -h).to_vec(), high.to_vec()).expect("constant bounds are valid"),
            action_space: BoxSpace::uniform(1, -MAX_TORQUE as f32, MAX_TORQUE as f32)
                .expect("constant bounds are valid"),
            layout: ObsLayout::from_pairs(&[("cos_theta", 1), ("sin_theta", 1), ("theta_dot", 1)])
                .expect("constant layout is valid"),
            term_names: ["angle", "velocity", "torque"].map(Arc::from),
        }
    }

    /// Pendulum-v1: the pendulum with gymnasium's 200-step time limit.
    pub fn v1() -> TimeLimit<Pendulum> {
        TimeLimit::new_unchecked(Self::new(), V1_MAX_STEPS)
    }

    /// `(theta, theta_dot)` in rad and rad/s; `theta` is not wrapped.
    pub fn state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// Puts the pendulum at `theta` rad, `theta_dot` rad/s (for tests and
    /// chosen starts), and returns the observation there.
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) -> Vec<f32> {
        self.theta = theta;
        self.theta_dot = theta_dot;
        self.obs()
    }

    fn obs(&self) -> Vec<f32> {
        vec![self.theta.cos() as f32, self.theta.sin() as f32, self.theta_dot as f32]
    }
}

impl Env for Pendulum {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.theta = self.rng.random_range(-PI..PI);
        self.theta_dot = self.rng.random_range(-1.0..1.0);
        self.obs()
    }

    /// # Panics
    ///
    /// If `action.len() != 1`. A NaN torque counts as 0, keeping the state
    /// finite; other torques are clipped to `[-2, 2]`.
    fn step(&mut self, action: &[f32]) -> Step {
        assert_eq!(action.len(), 1, "Pendulum takes 1 action, got {}", action.len());
        let u = if action[0].is_nan() { 0.0 } else { f64::from(action[0]).clamp(-MAX_TORQUE, MAX_TORQUE) };
        let (th, thdot) = (self.theta, self.theta_dot);

        // Bracketed as gymnasium's `0.1 * thdot**2`, for the same rounding.
        let wrapped = angle_normalize(th);
        let angle = wrapped * wrapped;
        let velocity = 0.1 * (thdot * thdot);
        let torque = 0.001 * (u * u);
        let reward = -(angle + velocity + torque);

        // Gymnasium's semi-implicit Euler step: the new speed moves theta.
        let accel = 3.0 * GRAVITY / (2.0 * LENGTH) * th.sin() + 3.0 / (MASS * LENGTH * LENGTH) * u;
        self.theta_dot = (thdot + accel * DT).clamp(-MAX_SPEED, MAX_SPEED);
        self.theta = th + self.theta_dot * DT;

        let [a, v, t] = self.term_names.clone();
        Step {
            obs: self.obs(),
            reward,
            terminated: false,
            truncated: false,
            info: Info { reward_terms: vec![(a, -angle), (v, -velocity), (t, -torque)], ..Info::default() },
        }
    }
}

impl Catalogue for Pendulum {
    fn layout(&self) -> &ObsLayout {
        &self.layout
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check_env;

    /// Gymnasium's formulas evaluated in Python (f64) from `theta = 1`,
    /// `theta_dot = -0.5`. Step 1 by hand: u = 0.5, costs 1^2, 0.1 * 0.25,
    /// 0.001 * 0.25; new speed -0.5 + (15 sin 1 + 3 * 0.5) * 0.05.
    /// Step 2's action -3 is clipped to -2.
    const ACTIONS: [f32; 3] = [0.5, -3.0, 1.5];
    /// `(angle, velocity, torque, reward)` terms of each step.
    const TERMS: [[f64; 4]; 3] = [
        [-1.0, -0.025, -0.00025, -1.02525],
        [-1.0207165202230009, -0.004247854496384978, -0.004, -1.0289643747193857],
        [-1.0761419173340556, -0.02930585451625249, -0.00225, -1.1076977718503083],
    ];
    /// `(theta, theta_dot)` after each step.
    const STATES: [[f64; 2]; 3] = [
        [1.010305161930296, 0.2061032386059224],
        [1.037372602941709, 0.5413488202282563],
        [1.1079802143461062, 1.4121522280879422],
    ];

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn steps_match_hand_computed_gymnasium_numbers() {
        let mut env = Pendulum::new();
        env.set_state(1.0, -0.5);
        for ((a, terms), state) in ACTIONS.iter().zip(TERMS).zip(STATES) {
            let step = env.step(&[*a]);
            let got: Vec<f64> = step.info.reward_terms.iter().map(|(_, v)| *v).collect();
            assert!(got.iter().zip(&terms[..3]).all(|(g, w)| close(*g, *w)), "{got:?} vs {terms:?}");
            assert!(close(step.reward, terms[3]), "{} vs {}", step.reward, terms[3]);
            let (th, thdot) = env.state();
            assert!(close(th, state[0]) && close(thdot, state[1]), "{:?} vs {state:?}", env.state());
            assert_eq!(step.obs, [th.cos() as f32, th.sin() as f32, thdot as f32]);
        }
    }

    #[test]
    fn terms_are_named_and_sum_to_the_reward() {
        let mut env = Pendulum::new();
        env.reset(Some(3));
        for i in 0..50 {
            let step = env.step(&[(i as f32 * 0.37).sin() * 2.5]);
            let names: Vec<&str> = step.info.reward_terms.iter().map(|(n, _)| &**n).collect();
            assert_eq!(names, ["angle", "velocity", "torque"]);
            assert!(step.info.reward_terms.iter().all(|(_, v)| *v <= 0.0));
            assert_eq!(step.info.reward_terms.iter().map(|(_, v)| v).sum::<f64>(), step.reward);
        }
    }

    #[test]
    fn speed_and_torque_are_clipped() {
        let mut env = Pendulum::new();
        env.set_state(0.0, 7.9);
        // 7.9 + (0 + 3 * 2) * 0.05 = 8.2, clipped to 8; theta = 8 * 0.05.
        let step = env.step(&[100.0]);
        assert_eq!(env.state(), (0.4, 8.0));
        assert!(close(step.reward, -(0.1 * 7.9 * 7.9 + 0.001 * 4.0)));
        env.set_state(0.0, -7.9);
        env.step(&[f32::NEG_INFINITY]);
        assert_eq!(env.state(), (-0.4, -8.0));
    }

    #[test]
    fn nan_torque_counts_as_zero() {
        let (mut a, mut b) = (Pendulum::new(), Pendulum::new());
        a.set_state(0.3, 0.1);
        b.set_state(0.3, 0.1);
        assert_eq!(a.step(&[f32::NAN]), b.step(&[0.0]));
    }

    #[test]
    fn angle_normalize_uses_python_modulo() {
        let cases = [(1.5 * PI, -0.5 * PI), (-1.5 * PI, 0.5 * PI), (PI, -PI), (-PI, -PI), (7.0, 7.0 - 2.0 * PI)];
        for (x, want) in cases {
            assert!(close(angle_normalize(x), want), "angle_normalize({x}) = {}", angle_normalize(x));
        }
        // The cost of a pendulum wound 1.5 turns is that of a half turn.
        let mut env = Pendulum::new();
        env.set_state(3.0 * PI, 0.0);
        assert!(close(env.step(&[0.0]).reward, -PI * PI));
    }

    #[test]
    fn resets_are_uniform_in_the_start_box_and_seeded() {
        let mut env = Pendulum::new();
        let (mut lo, mut hi) = ((0.0f64, 0.0f64), (0.0f64, 0.0f64));
        for seed in 0..300 {
            let obs = env.reset(Some(seed));
            let (th, thdot) = env.state();
            assert!((-PI..PI).contains(&th) && (-1.0..1.0).contains(&thdot));
            assert_eq!(obs, [th.cos() as f32, th.sin() as f32, thdot as f32]);
            lo = (lo.0.min(th), lo.1.min(thdot));
            hi = (hi.0.max(th), hi.1.max(thdot));
        }
        assert!(lo.0 < -3.0 && hi.0 > 3.0 && lo.1 < -0.95 && hi.1 > 0.95, "{lo:?} {hi:?}");
        assert_eq!(env.reset(Some(42)), env.reset(Some(42)));
        assert_ne!(env.reset(Some(42)), env.reset(Some(43)));
    }

    #[test]
    fn never_ends_by_itself_but_v1_truncates_at_200() {
        let mut env = Pendulum::new();
        env.reset(Some(0));
        assert!((0..1000).map(|_| env.step(&[2.0])).all(|s| !s.terminated && !s.truncated));
        let mut v1 = Pendulum::v1();
        v1.reset(Some(0));
        let ends: Vec<usize> = (1..=200).filter(|_| v1.step(&[0.0]).truncated).collect();
        assert_eq!(ends, [200]);
        assert_eq!(v1.max_steps(), V1_MAX_STEPS);
    }

    #[test]
    fn spaces_and_layout() {
        let mut env = Pendulum::v1();
        assert_eq!(env.observation_space().high(), [1.0, 1.0, 8.0]);
        assert_eq!(env.observation_space().low(), [-1.0, -1.0, -8.0]);
        assert_eq!((env.action_space().low(), env.action_space().high()), (&[-2.0f32][..], &[2.0f32][..]));
        assert_eq!(env.layout().names().collect::<Vec<_>>(), ["cos_theta", "sin_theta", "theta_dot"]);
        env.reset(Some(0));
        assert!(env.step(&[0.0]).info.joint_pos_action_units.is_empty());
    }

    #[test]
    fn passes_check_env() {
        for seed in [0, 1, u64::MAX] {
            check_env(&mut Pendulum::v1(), seed).unwrap();
        }
    }
}
