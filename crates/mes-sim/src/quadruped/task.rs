//! What a quadruped env is asked to do: the reward, early termination and
//! initial states of one skill. Tasks see the true state ([`Measurement`]);
//! the policy sees the filtered, possibly faulty, catalogue.

use std::fmt::Debug;
use std::sync::Arc;

use rand_chacha::ChaCha8Rng;

use super::model::QuadrupedModel;
use super::world::{ContactSummary, RobotState};

/// The robot's state after a policy step: poses, base velocities and joint
/// positions as simulated; joint velocities, torques and foot forces as
/// measured, i.e. low-pass filtered like the observation (section 3.2.1).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Measurement {
    /// Time since the episode started, s.
    pub time_s: f64,
    /// The phase vector of eq. 14, `(sin(Omega t), cos(Omega t))`.
    pub phase: [f64; 2],
    /// Base frame position in the world, m.
    pub base_pos: [f64; 3],
    /// Base roll and pitch, rad (ZYX Euler angles).
    pub roll_pitch: [f64; 2],
    /// Base yaw, rad.
    pub yaw: f64,
    /// Base velocity, body frame, m/s.
    pub lin_vel: [f64; 3],
    /// Base angular velocity, body frame, rad/s.
    pub ang_vel: [f64; 3],
    /// Unit gravity vector in the body frame (`g^l`).
    pub gravity: [f64; 3],
    /// Joint positions (rad), velocities (rad/s, filtered), applied torques
    /// (N m, filtered).
    pub q: [f64; 12],
    pub qdot: [f64; 12],
    pub torque: [f64; 12],
    /// Foot positions relative to the base, body frame, m.
    pub foot_pos: [[f64; 3]; 4],
    /// Foot normal contact force, N (filtered), and contact state (filtered
    /// force above [`crate::CONTACT_FORCE_THRESHOLD`]).
    pub foot_force: [f64; 4],
    pub foot_contact: [bool; 4],
    /// Contacts other than the feet.
    pub contacts: ContactSummary,
    /// The policy's action this step and the one before, [-1, 1] units.
    pub action: [f64; 12],
    pub prev_action: [f64; 12],
}

/// What a task decides about one step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Sum of the weighted terms.
    pub reward: f64,
    /// An early termination criterion holds (section 3.2.4).
    pub terminated: bool,
}

/// What tasks know about the robot to build initial states.
#[derive(Clone, Copy, Debug)]
pub struct ResetContext<'a> {
    pub model: &'a QuadrupedModel,
    /// Nominal joint positions, rad.
    pub nominal_q: &'a [f64; 12],
    /// Base height at the nominal stance, feet on flat ground, m.
    pub nominal_height: f64,
}

/// One skill: reward terms (reported by name), termination and reference
/// state initialisation.
pub trait Task: Send + Debug {
    /// A short name, e.g. `stand`.
    fn name(&self) -> &str;
    /// Names of the weighted reward terms, in the order `evaluate` fills.
    fn term_names(&self) -> &[Arc<str>];
    /// The largest reward a step can earn (sum of weights).
    fn max_reward(&self) -> f64;
    /// Time (s) the episode's clock starts at, read after
    /// [`Task::initial_state`]: reference state initialisation starts the
    /// phase of eq. 14 where the sampled reference frame is.
    fn start_time_s(&self) -> f64 {
        0.0
    }
    /// Period of the phase vector (eq. 14), s, when the task has one.
    fn phase_period_s(&self) -> Option<f64> {
        None
    }
    /// Scales the regularisation terms' weights by `scale` in [0, 1]
    /// (curricula, section 3.2.4); tasks without any ignore it.
    fn set_regularisation_scale(&mut self, _scale: f64) {}
    /// The state a new episode starts in.
    fn initial_state(&mut self, rng: &mut ChaCha8Rng, ctx: &ResetContext<'_>) -> RobotState;
    /// Fills `terms` (weighted) and decides termination.
    fn evaluate(&mut self, m: &Measurement, terms: &mut [f64]) -> Outcome;
}
