//! The on-robot control stack of section 3.1 without a simulator: raw
//! measurements of one 400 Hz tick in, joint torques out; at every 16th
//! tick the 25 Hz policy is asked for an action on the observation the env
//! would have given it. Built from a [`QuadrupedEnv`], it runs the env's own
//! parts (the [`Sensors`] filters, mes-pd's [`MultiRateLoop`], the
//! [`ActionMap`] and the catalogue), in the env's order, so a recorded env
//! episode replays through it to the same torques (a test).

use mes_pd::{JointConfig, LoopConfig, MultiRateLoop, Plant};

use super::action_map::ActionMap;
use super::catalogue::Catalogue as Columns;
use super::env::QuadrupedEnv;
use super::model::NUM_JOINTS;
use super::sensors::{self, CONTACT_FORCE_THRESHOLD, RawSignals, Sensors};
use crate::error::SimError;

/// What the robot measures at one 400 Hz tick, unfiltered.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickInput {
    /// Joint positions, rad, in the model's joint order.
    pub q: [f64; NUM_JOINTS],
    /// Joint velocities, rad/s.
    pub qdot: [f64; NUM_JOINTS],
    /// Base velocities, gravity, height and foot forces. `signals.torque`
    /// is ignored: the stack uses the torques it commanded at the last tick,
    /// as the simulator measures them.
    pub signals: RawSignals,
}

/// One tick of an env episode as [`QuadrupedEnv::record_ticks`] keeps it:
/// the measurements the loop read and the torques (N m) it applied.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickRecord {
    pub input: TickInput,
    pub tau: [f64; NUM_JOINTS],
}

/// The filters, loop, action map and observation layout of one env, driven
/// by measurements instead of a world. Ticks do not allocate.
#[derive(Clone, Debug)]
pub struct ControlStack {
    control: MultiRateLoop,
    loop_config: LoopConfig,
    joints: Vec<JointConfig>,
    sensors: Sensors,
    map: ActionMap,
    columns: Vec<usize>,
    full: Vec<f64>,
    obs: Vec<f32>,
    nominal_q: [f64; NUM_JOINTS],
    phase_period_s: f64,
    policy_hz: f64,
    ticks_per_step: usize,
    /// Ticks since the reset.
    ticks: usize,
    /// The phase clock's time at the reset, s (the task's RSI start time).
    start_time_s: f64,
    action: [f64; NUM_JOINTS],
    tau: [f64; NUM_JOINTS],
    started: bool,
}

impl ControlStack {
    /// The stack of `env`'s config: its gains, limits, filters, rates and
    /// observed variables, with the torque limits of the env's current
    /// episode (the URDF's efforts before any reset). Faults, pushes and the
    /// rest of the randomisation stay in the simulator.
    pub fn of(env: &QuadrupedEnv) -> Result<Self, SimError> {
        let config = env.config();
        let limits = &env.dynamics().torque_limit;
        let (loop_config, joints) = (config.control.loop_config(), config.control.joints(env.model(), limits));
        let control = MultiRateLoop::new(&loop_config, &joints)?;
        Ok(Self {
            loop_config,
            joints,
            ticks_per_step: control.ticks_per_policy_step(),
            control,
            sensors: Sensors::new(config.observation.filter, config.control.pd_hz)?,
            map: *env.action_map(),
            columns: env.columns().to_vec(),
            full: vec![0.0; env.catalogue().dim()],
            obs: vec![0.0; env.columns().len()],
            nominal_q: *env.nominal_q(),
            phase_period_s: env.phase_period_s(),
            policy_hz: config.control.policy_hz,
            ticks: 0,
            start_time_s: 0.0,
            action: [0.0; NUM_JOINTS],
            tau: [0.0; NUM_JOINTS],
            started: false,
        })
    }

    /// Clamps torques at `limits`, N m per joint (the actuators' own, or a
    /// randomised sim episode's), from the next reset on.
    pub fn set_torque_limits(&mut self, limits: &[f64; NUM_JOINTS]) -> Result<(), SimError> {
        let mut joints = self.joints.clone();
        for (j, &t) in joints.iter_mut().zip(limits) {
            j.limits.tau_max = t;
        }
        self.control = MultiRateLoop::new(&self.loop_config, &joints)?;
        self.joints = joints;
        Ok(())
    }

    /// Width of the policy's observation.
    pub fn obs_dim(&self) -> usize {
        self.columns.len()
    }

    /// Ticks per policy step (16 at 25 Hz / 400 Hz).
    pub fn ticks_per_step(&self) -> usize {
        self.ticks_per_step
    }

    /// Starts an episode from `input`: the filters settle on it, the
    /// targets hold its pose, and the phase clock starts at `start_time_s`
    /// (the env's task start time; 0 for tasks without a phase).
    pub fn reset(&mut self, input: &TickInput, start_time_s: f64) {
        let action = self.map.action(&input.q).map(|a| a.clamp(-1.0, 1.0));
        self.reset_to(input, start_time_s, action);
    }

    /// [`ControlStack::reset`] with the observation's previous action given
    /// (the env takes it from the start state it set, before the world
    /// rounds the joints to f32: a replay passes the env's).
    pub fn reset_to(&mut self, input: &TickInput, start_time_s: f64, action: [f64; NUM_JOINTS]) {
        let mut signals = input.signals;
        signals.torque = [0.0; NUM_JOINTS];
        self.sensors.reset_from(&signals);
        self.control.reset(&mut Measured { input, tau: &mut self.tau });
        self.tau = [0.0; NUM_JOINTS];
        self.action = action;
        self.ticks = 0;
        self.start_time_s = start_time_s;
        self.started = true;
    }

    /// One tick: filters `input`, asks `policy` for an action in [-1, 1]
    /// when a policy step is due (`policy(obs, action)`), and returns the
    /// torques to apply, N m. A first call without [`ControlStack::reset`]
    /// resets on `input`.
    pub fn tick(
        &mut self,
        input: &TickInput,
        policy: impl FnOnce(&[f32], &mut [f64; NUM_JOINTS]),
    ) -> &[f64; NUM_JOINTS] {
        if !self.started {
            self.reset(input, 0.0);
        }
        if self.ticks > 0 {
            // The env filters the signals after each world step, with the
            // torques that step applied: here they arrive with the next tick.
            let mut signals = input.signals;
            signals.torque = self.tau;
            self.sensors.update_from(&signals);
        }
        if self.ticks.is_multiple_of(self.ticks_per_step) {
            self.observe();
            let mut a = self.action;
            policy(&self.obs, &mut a);
            self.action = a.map(|x| if x.is_finite() { x.clamp(-1.0, 1.0) } else { 0.0 });
            let targets = self.map.targets(&self.action);
            self.control.set_action(&targets).expect("finite targets of the right length");
        }
        self.control.tick(&mut Measured { input, tau: &mut self.tau });
        self.ticks += 1;
        &self.tau
    }

    /// The observation of the last policy step.
    pub fn observation(&self) -> &[f32] {
        &self.obs
    }

    /// The last action, [-1, 1] units.
    pub fn action(&self) -> &[f64; NUM_JOINTS] {
        &self.action
    }

    /// The env's catalogue vector from the filtered signals, then its columns.
    fn observe(&mut self) {
        let f = self.sensors.filtered();
        let time_s = self.start_time_s + (self.ticks / self.ticks_per_step) as f64 / self.policy_hz;
        let angle = std::f64::consts::TAU * time_s / self.phase_period_s;
        let phase = [angle.sin(), angle.cos()];
        let contact: [f64; 4] =
            std::array::from_fn(|i| (f[sensors::FOOT_FORCE][i] > CONTACT_FORCE_THRESHOLD) as u8 as f64);
        let (q, qdot) = self.control.observation();
        Columns {
            lin_vel: &f[sensors::LIN_VEL],
            ang_vel: &f[sensors::ANG_VEL],
            gravity: &f[sensors::GRAVITY],
            phase: &phase,
            q,
            qdot,
            torque: &f[sensors::TORQUE],
            foot_contact: &contact,
            foot_force: &f[sensors::FOOT_FORCE],
            height: f[sensors::HEIGHT],
            prev_action: &self.action,
            q_offset: &self.nominal_q,
        }
        .write(&mut self.full);
        for (o, &c) in self.obs.iter_mut().zip(&self.columns) {
            *o = self.full[c] as f32;
        }
    }
}

/// The loop's plant when the measurements come from outside: it reads them
/// and keeps the torques; stepping is the robot's (or another simulator's).
struct Measured<'a> {
    input: &'a TickInput,
    tau: &'a mut [f64; NUM_JOINTS],
}

impl Plant for Measured<'_> {
    fn read(&mut self, q: &mut [f64], qdot: &mut [f64]) {
        q.copy_from_slice(&self.input.q);
        qdot.copy_from_slice(&self.input.qdot);
    }

    fn apply(&mut self, tau: &[f64]) {
        self.tau.copy_from_slice(tau);
    }

    fn step(&mut self) {}
}
