//! What the robot measures: the 400 Hz signals behind the state catalogue
//! (Figure 3), low-pass filtered as in section 3.2.1, and the [`Plant`]
//! adapter that lets mes-pd's loop drive a [`World`].

use mes_pd::{Butterworth, FilterBank, FilterConfig, Plant};
use rapier3d::prelude::*;

use super::control_stack::{TickInput, TickRecord};
use super::world::World;
use crate::error::SimError;

/// Channels of the filtered signal vector, in order.
pub(crate) const LIN_VEL: std::ops::Range<usize> = 0..3;
pub(crate) const ANG_VEL: std::ops::Range<usize> = 3..6;
pub(crate) const GRAVITY: std::ops::Range<usize> = 6..9;
pub(crate) const HEIGHT: usize = 9;
pub(crate) const TORQUE: std::ops::Range<usize> = 10..22;
pub(crate) const FOOT_FORCE: std::ops::Range<usize> = 22..26;
const CHANNELS: usize = 26;

/// A foot is in contact when its (filtered) normal force exceeds this, N: 2% of
/// the load of one foot of the standing 30 kg robot.
pub const CONTACT_FORCE_THRESHOLD: f64 = 5.0;

/// The physical signals at one instant, unfiltered.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RawSignals {
    /// Base centre-of-mass velocity, body frame, m/s.
    pub lin_vel: [f64; 3],
    /// Base angular velocity, body frame, rad/s.
    pub ang_vel: [f64; 3],
    /// Unit gravity direction in the body frame (`[0, 0, -1]` level).
    pub gravity: [f64; 3],
    /// Base frame height above z = 0, m.
    pub height: f64,
    /// Applied joint torques, N m.
    pub torque: [f64; 12],
    /// Foot contact force magnitudes, N.
    pub foot_force: [f64; 4],
}

impl RawSignals {
    pub(crate) fn read(world: &World, torque: &[f64]) -> Self {
        let pose = world.base_pose();
        let inv = pose.rotation.inverse();
        let (v, w) = world.base_velocity();
        let arr = |x: Vector| [x.x as f64, x.y as f64, x.z as f64];
        let mut out = RawSignals {
            lin_vel: arr(inv * v),
            ang_vel: arr(inv * w),
            gravity: arr(inv * -Vector::Z),
            height: pose.translation.z as f64,
            ..RawSignals::default()
        };
        out.torque.copy_from_slice(torque);
        world.foot_forces(&mut out.foot_force);
        out
    }

    fn write(&self, out: &mut [f64; CHANNELS]) {
        out[LIN_VEL].copy_from_slice(&self.lin_vel);
        out[ANG_VEL].copy_from_slice(&self.ang_vel);
        out[GRAVITY].copy_from_slice(&self.gravity);
        out[HEIGHT] = self.height;
        out[TORQUE].copy_from_slice(&self.torque);
        out[FOOT_FORCE].copy_from_slice(&self.foot_force);
    }
}

/// The measured base, torque and contact signals, filtered at the PD rate.
#[derive(Clone, Debug)]
pub(crate) struct Sensors {
    bank: FilterBank,
    raw: RawSignals,
    buf: [f64; CHANNELS],
    filtered: [f64; CHANNELS],
}

impl Sensors {
    pub(crate) fn new(filter: FilterConfig, pd_hz: f64) -> Result<Self, SimError> {
        let design = Butterworth::low_pass(filter, pd_hz)?;
        Ok(Self {
            bank: FilterBank::new(&design, CHANNELS),
            raw: RawSignals::default(),
            buf: [0.0; CHANNELS],
            filtered: [0.0; CHANNELS],
        })
    }

    /// Settles the filters on the world's current state.
    pub(crate) fn reset(&mut self, world: &World) {
        self.reset_from(&RawSignals::read(world, &[0.0; 12]));
    }

    /// Settles the filters on `raw`.
    pub(crate) fn reset_from(&mut self, raw: &RawSignals) {
        self.raw = *raw;
        self.raw.write(&mut self.buf);
        self.bank.reset(&self.buf);
        self.filtered = self.buf;
    }

    fn update(&mut self, world: &World, torque: &[f64]) {
        self.update_from(&RawSignals::read(world, torque));
    }

    /// Filters one new sample.
    pub(crate) fn update_from(&mut self, raw: &RawSignals) {
        self.raw = *raw;
        self.raw.write(&mut self.buf);
        self.bank.filter(&self.buf, &mut self.filtered);
    }

    /// The last unfiltered signals.
    pub(crate) fn raw(&self) -> &RawSignals {
        &self.raw
    }

    pub(crate) fn filtered(&self) -> &[f64; CHANNELS] {
        &self.filtered
    }
}

/// Lets [`mes_pd::MultiRateLoop`] drive a world; each step also feeds the
/// sensor filters and, when set, applies a pending base push.
pub(crate) struct WorldPlant<'a> {
    pub world: &'a mut World,
    pub sensors: &'a mut Sensors,
    pub tau: [f64; 12],
    /// When set, each tick's measurements and torques are appended here.
    pub log: Option<&'a mut Vec<TickRecord>>,
}

impl Plant for WorldPlant<'_> {
    fn read(&mut self, q: &mut [f64], qdot: &mut [f64]) {
        self.world.joint_state(q, qdot);
        if let Some(log) = self.log.as_deref_mut() {
            let mut input = TickInput { signals: self.sensors.raw, ..TickInput::default() };
            input.q.copy_from_slice(q);
            input.qdot.copy_from_slice(qdot);
            log.push(TickRecord { input, tau: [0.0; 12] });
        }
    }

    fn apply(&mut self, tau: &[f64]) {
        self.tau.copy_from_slice(tau);
        self.world.apply_joint_torques(tau);
        if let Some(last) = self.log.as_deref_mut().and_then(|l| l.last_mut()) {
            last.tau.copy_from_slice(tau);
        }
    }

    fn step(&mut self) {
        self.world.step();
        self.sensors.update(self.world, &self.tau);
    }
}
