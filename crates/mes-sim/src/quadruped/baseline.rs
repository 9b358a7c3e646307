//! The baseline trotting controller: the imitation reference of the trot
//! task (section 3.3) and the model-based baseline of section 6.1.
//!
//! A periodic foot-trajectory generator (diagonal pairs LF+RH and RF+LH in
//! antiphase) with Raibert-style foot placement, body-attitude and heading
//! feedback, turned into joint targets by the analytic leg IK and tracked by
//! the env's PD loop. It acts at the policy rate through the same actions a
//! learned policy uses.

use serde::{Deserialize, Serialize};

use super::kinematics::LegGeometry;
use super::model::QuadrupedModel;
use super::task::Measurement;
use crate::error::SimError;

/// Gait parameters.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct TrotConfig {
    /// Gait cycle, s (typical 0.4 to 0.6). A whole number of policy periods
    /// (0.4 s = 10 at 25 Hz) makes every cycle sample the same phases, so the
    /// gait and its recorded reference repeat exactly.
    pub period_s: f64,
    /// Fraction of the cycle a foot is on the ground (0.5 for a trot).
    pub duty: f64,
    /// Peak foot lift during swing, m.
    pub swing_height: f64,
    /// Commanded forward velocity, m/s.
    pub velocity: f64,
    /// Base height the stance legs hold, m (kinematic, before PD sag).
    pub height: f64,
    /// Raibert gain: landing point shift per m/s of velocity error, s.
    pub raibert_gain: f64,
    /// Integral of the velocity error, m per (m/s) s: removes the steady
    /// drift that PD sag under load adds to every stance.
    pub velocity_integral_gain: f64,
    /// Leg-length change per rad of roll or pitch times the hip's distance
    /// from the centre, dimensionless.
    pub attitude_gain: f64,
    /// Speed difference between the sides' stance feet per rad of heading
    /// error, m/s per rad (the stride differs by this times the stance time).
    pub heading_gain: f64,
    /// How far ahead of the measurement the targets aim, s: the action
    /// filter and PD tracking lag.
    pub lead_s: f64,
}

impl Default for TrotConfig {
    fn default() -> Self {
        Self {
            period_s: 0.4,
            duty: 0.5,
            swing_height: 0.08,
            velocity: 0.5,
            height: 0.44,
            raibert_gain: 0.1,
            velocity_integral_gain: 0.2,
            attitude_gain: 1.0,
            heading_gain: 0.2,
            lead_s: 0.04,
        }
    }
}

impl TrotConfig {
    pub fn validate(&self) -> Result<(), SimError> {
        let check = |field: &str, v, lo, hi| SimError::check_range(format!("trot.{field}"), v, lo, hi);
        check("period_s", self.period_s, 0.1, 2.0)?;
        check("duty", self.duty, 0.2, 0.8)?;
        check("swing_height", self.swing_height, 0.0, 0.2)?;
        check("velocity", self.velocity, -1.5, 1.5)?;
        check("height", self.height, 0.2, 0.5)?;
        check("raibert_gain", self.raibert_gain, 0.0, 1.0)?;
        check("velocity_integral_gain", self.velocity_integral_gain, 0.0, 5.0)?;
        check("attitude_gain", self.attitude_gain, 0.0, 5.0)?;
        check("heading_gain", self.heading_gain, 0.0, 2.0)?;
        check("lead_s", self.lead_s, 0.0, 0.2)
    }
}

/// Legs LF, RF, LH, RH: LF and RH swing together, half a cycle from RF and LH.
const PHASE_OFFSET: [f64; 4] = [0.0, 0.5, 0.5, 0.0];

/// The controller. It keeps one state, the integral of the velocity error:
/// call [`BaselineTrot::reset`] at every episode start and
/// [`BaselineTrot::targets`] once per policy step.
#[derive(Clone, Debug)]
pub struct BaselineTrot {
    config: TrotConfig,
    legs: [LegGeometry; 4],
    foot_radius: f64,
    /// Foot shift from the integral term, m, bounded to +-0.1.
    integral: f64,
    last_time_s: Option<f64>,
}

impl BaselineTrot {
    pub fn new(model: &QuadrupedModel, config: TrotConfig) -> Result<Self, SimError> {
        config.validate()?;
        let mut legs = Vec::with_capacity(4);
        for leg in 0..4 {
            legs.push(LegGeometry::new(model, leg).ok_or_else(|| SimError::Model {
                path: model.path().into(),
                message: format!("leg {leg}: not the HAA(x)-HFE(y)-KFE(y) geometry the trot controller's IK solves"),
            })?);
        }
        Ok(Self {
            config,
            legs: legs.try_into().expect("four legs"),
            foot_radius: model.foot_radius(),
            integral: 0.0,
            last_time_s: None,
        })
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.last_time_s = None;
    }

    pub fn config(&self) -> &TrotConfig {
        &self.config
    }

    /// Gait phase in [0, 1) at time `t`, s.
    pub fn phase(&self, t: f64) -> f64 {
        (t / self.config.period_s).rem_euclid(1.0)
    }

    /// Whether each foot is planned on the ground at phase `phase`.
    pub fn planned_contacts(&self, phase: f64) -> [bool; 4] {
        std::array::from_fn(|leg| (phase + PHASE_OFFSET[leg]).rem_euclid(1.0) < self.config.duty)
    }

    /// Joint targets (rad, canonical order) for the next policy period.
    pub fn targets(&mut self, m: &Measurement) -> [f64; 12] {
        let c = self.config;
        let error = m.lin_vel[0] - c.velocity;
        if let Some(t) = self.last_time_s {
            let dt = (m.time_s - t).clamp(0.0, 0.1);
            self.integral = (self.integral + c.velocity_integral_gain * error * dt).clamp(-0.1, 0.1);
        }
        self.last_time_s = Some(m.time_s);
        let phase = self.phase(m.time_s + c.lead_s);
        let stance_s = c.period_s * c.duty;
        let stride = c.velocity * stance_s;
        let [roll, pitch] = m.roll_pitch;
        // Turn back towards yaw 0: a longer stride on the side away from the turn.
        let heading = -c.heading_gain * wrap(m.yaw);
        let mut q = [0.0; 12];
        for (leg, g) in self.legs.iter().enumerate() {
            let side = if g.hip[1] > 0.0 { 1.0 } else { -1.0 };
            let step = stride - side * heading * stance_s;
            let s = (phase + PHASE_OFFSET[leg]).rem_euclid(1.0);
            let (x, lift) = if s < c.duty {
                (step / 2.0 - step * s / c.duty, 0.0)
            } else {
                let u = (s - c.duty) / (1.0 - c.duty);
                // Cycloid: zero velocity at lift-off and touch-down.
                let w = u - (std::f64::consts::TAU * u).sin() / std::f64::consts::TAU;
                (-step / 2.0 + step * w, c.swing_height * (1.0 - (std::f64::consts::TAU * u).cos()) / 2.0)
            };
            // Raibert-style velocity feedback on every foot: moving too fast, a
            // swing foot lands further ahead and a stance foot pushes back.
            let x = x + c.raibert_gain * error + self.integral;
            // Level the base: the raised side shortens its legs.
            let level = c.attitude_gain * (roll * g.hip[1] - pitch * g.hip[0]);
            let foot = [g.hip[0] + x, g.hip[1] + g.offset, -(c.height - self.foot_radius) + lift + level];
            q[3 * leg..3 * leg + 3].copy_from_slice(&g.inverse(foot));
        }
        q
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feet(trot: &mut BaselineTrot, m: &Measurement) -> Vec<[f64; 3]> {
        let q = trot.targets(m);
        (0..4).map(|leg| trot.legs[leg].forward([q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]])).collect()
    }

    #[test]
    fn attitude_feedback_shortens_the_raised_side() {
        let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
        let config = TrotConfig { swing_height: 0.0, velocity: 0.0, ..TrotConfig::default() };
        let mut trot = BaselineTrot::new(&model, config).unwrap();
        let level = feet(&mut trot, &Measurement::default());
        // Roll about +x lifts the left side (+y): left feet rise (shorter legs).
        let rolled = feet(&mut trot, &Measurement { roll_pitch: [0.1, 0.0], ..Measurement::default() });
        for (leg, (r, l)) in rolled.iter().zip(&level).enumerate() {
            let left = trot.legs[leg].hip[1] > 0.0;
            assert_eq!(r[2] > l[2], left, "leg {leg}: {} vs level {}", r[2], l[2]);
        }
        // Pitch about +y lowers the nose (+x): the raised hind legs shorten.
        let pitched = feet(&mut trot, &Measurement { roll_pitch: [0.0, 0.1], ..Measurement::default() });
        for (leg, (p, l)) in pitched.iter().zip(&level).enumerate() {
            let hind = trot.legs[leg].hip[0] < 0.0;
            assert_eq!(p[2] > l[2], hind, "leg {leg}: {} vs level {}", p[2], l[2]);
        }
    }

    #[test]
    fn diagonal_pairs_alternate() {
        let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
        let trot = BaselineTrot::new(&model, TrotConfig::default()).unwrap();
        for k in 0..20 {
            let c = trot.planned_contacts(k as f64 / 20.0);
            assert_eq!(c[0], c[3], "LF and RH together");
            assert_eq!(c[1], c[2], "RF and LH together");
            assert_ne!(c[0], c[1], "the pairs alternate at duty 0.5");
        }
    }
}
