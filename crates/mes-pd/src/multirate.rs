//! The two control loops of section 3.1: a policy step at 25 Hz sets targets
//! that 16 PD ticks at 400 Hz track.

use serde::Deserialize;

use crate::{ActionShaper, Butterworth, FilterBank, FilterConfig, JointConfig, PdController, PdError};

/// The robot (simulated or real) as the PD loop sees it. Every slice has one
/// entry per joint, in the loop's joint order.
pub trait Plant {
    /// Writes the measured joint positions (rad) and velocities (rad/s).
    fn read(&mut self, q: &mut [f64], qdot: &mut [f64]);
    /// Commands joint torques (N m) for the next step.
    fn apply(&mut self, tau: &[f64]);
    /// Advances the plant by one PD period, `1 / pd_hz`.
    fn step(&mut self);
}

/// Rates and filters of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// High-level (policy) rate, Hz; 25 in the paper.
    pub policy_hz: f64,
    /// Joint impedance (PD) rate, Hz, an integer multiple of `policy_hz`; 400
    /// in the paper.
    pub pd_hz: f64,
    /// Low-pass on measured joint positions, run at `pd_hz` (section 3.2.1: first order).
    pub position_filter: FilterConfig,
    /// Low-pass on measured joint velocities, run at `pd_hz`.
    pub velocity_filter: FilterConfig,
    /// Low-pass on the policy's targets, run at `pd_hz` (section 3.1).
    pub action_filter: FilterConfig,
}

impl LoopConfig {
    /// The paper's rates (25 Hz / 400 Hz) and first-order state filters. The
    /// cutoffs are this project's defaults, below the 12.5 Hz Nyquist rate of
    /// the policy's samples; set them per robot from [`crate::propose_cutoff`].
    pub fn paper() -> Self {
        Self {
            policy_hz: 25.0,
            pd_hz: 400.0,
            position_filter: FilterConfig { order: 1, cutoff_hz: 10.0 },
            velocity_filter: FilterConfig { order: 1, cutoff_hz: 10.0 },
            action_filter: FilterConfig { order: 2, cutoff_hz: 8.0 },
        }
    }

    /// PD ticks per policy step, `pd_hz / policy_hz`, which must be a whole number.
    pub fn ticks_per_policy_step(&self) -> Result<usize, PdError> {
        for (field, hz) in [("policy_hz", self.policy_hz), ("pd_hz", self.pd_hz)] {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(PdError::invalid(field, hz, "must be finite and > 0"));
            }
        }
        let ratio = self.pd_hz / self.policy_hz;
        let ticks = ratio.round();
        if ticks < 1.0 || (ratio - ticks).abs() > 1e-9 * ratio {
            return Err(PdError::invalid("pd_hz", self.pd_hz, "must be an integer multiple of policy_hz"));
        }
        Ok(ticks as usize)
    }

    /// Checks the rates and that every filter can be designed at `pd_hz`.
    pub fn validate(&self) -> Result<(), PdError> {
        self.ticks_per_policy_step()?;
        self.position_filter.validate(self.pd_hz, "position_filter")?;
        self.velocity_filter.validate(self.pd_hz, "velocity_filter")?;
        self.action_filter.validate(self.pd_hz, "action_filter")
    }
}

/// The multi-rate loop: [`MultiRateLoop::policy_step`] takes a policy action
/// (target joint positions, rad) and runs `pd_hz / policy_hz` ticks. A tick
/// reads the plant, filters the state for the next observation, shapes the
/// target, computes eq. 1 and applies it; it does not allocate.
///
/// The PD law uses the raw measurements: the state filters feed the policy
/// only, because their phase lag inside the 400 Hz loop would erode its damping.
#[derive(Debug, Clone)]
pub struct MultiRateLoop {
    ticks_per_step: usize,
    pd: PdController,
    shaper: ActionShaper,
    position_filter: FilterBank,
    velocity_filter: FilterBank,
    action: Vec<f64>,
    q: Vec<f64>,
    qdot: Vec<f64>,
    q_filtered: Vec<f64>,
    qdot_filtered: Vec<f64>,
    q_target: Vec<f64>,
    tau: Vec<f64>,
}

impl MultiRateLoop {
    pub fn new(config: &LoopConfig, joints: &[JointConfig]) -> Result<Self, PdError> {
        config.validate()?;
        if joints.is_empty() {
            return Err(PdError::Length { what: "joints", expected: 1, found: 0 });
        }
        let n = joints.len();
        let design = |f: FilterConfig| Butterworth::low_pass(f, config.pd_hz);
        let action_filter = design(config.action_filter)?;
        Ok(Self {
            ticks_per_step: config.ticks_per_policy_step()?,
            pd: PdController::new(joints)?,
            shaper: ActionShaper::new(&action_filter, joints, config.pd_hz)?,
            position_filter: FilterBank::new(&design(config.position_filter)?, n),
            velocity_filter: FilterBank::new(&design(config.velocity_filter)?, n),
            action: vec![0.0; n],
            q: vec![0.0; n],
            qdot: vec![0.0; n],
            q_filtered: vec![0.0; n],
            qdot_filtered: vec![0.0; n],
            q_target: vec![0.0; n],
            tau: vec![0.0; n],
        })
    }

    pub fn dof(&self) -> usize {
        self.action.len()
    }

    pub fn ticks_per_policy_step(&self) -> usize {
        self.ticks_per_step
    }

    /// Starts from the plant's current state: the filters settle on it and the
    /// target holds the current pose, so nothing jumps at the first tick.
    pub fn reset<P: Plant + ?Sized>(&mut self, plant: &mut P) {
        plant.read(&mut self.q, &mut self.qdot);
        self.position_filter.reset(&self.q);
        self.velocity_filter.reset(&self.qdot);
        self.q_filtered.copy_from_slice(&self.q);
        self.qdot_filtered.copy_from_slice(&self.qdot);
        self.shaper.reset(&self.q);
        self.action.copy_from_slice(&self.q);
        self.q_target.copy_from_slice(&self.q);
        self.tau.fill(0.0);
    }

    /// Sets the policy's target joint positions (rad). A non-finite entry is
    /// an error and leaves the previous action in place.
    pub fn set_action(&mut self, action: &[f64]) -> Result<(), PdError> {
        if action.len() != self.dof() {
            return Err(PdError::Length { what: "action", expected: self.dof(), found: action.len() });
        }
        if let Some((joint, &value)) = action.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(PdError::NonFiniteAction { joint, value });
        }
        self.action.copy_from_slice(action);
        Ok(())
    }

    /// One PD period: read, filter the state, shape the target, eq. 1, apply, step.
    #[inline]
    pub fn tick<P: Plant + ?Sized>(&mut self, plant: &mut P) {
        plant.read(&mut self.q, &mut self.qdot);
        self.position_filter.filter(&self.q, &mut self.q_filtered);
        self.velocity_filter.filter(&self.qdot, &mut self.qdot_filtered);
        self.shaper.shape(&self.action, &mut self.q_target);
        self.pd.torques(&self.q_target, &self.q, &self.qdot, &mut self.tau);
        plant.apply(&self.tau);
        plant.step();
    }

    /// One policy period: sets `action`, then runs
    /// [`MultiRateLoop::ticks_per_policy_step`] ticks.
    pub fn policy_step<P: Plant + ?Sized>(&mut self, plant: &mut P, action: &[f64]) -> Result<(), PdError> {
        self.set_action(action)?;
        for _ in 0..self.ticks_per_step {
            self.tick(plant);
        }
        Ok(())
    }

    /// The filtered joint positions (rad) and velocities (rad/s) for the
    /// policy's next observation.
    pub fn observation(&self) -> (&[f64], &[f64]) {
        (&self.q_filtered, &self.qdot_filtered)
    }

    /// The shaped targets (rad) of the last tick.
    pub fn targets(&self) -> &[f64] {
        &self.q_target
    }

    /// The torques (N m) of the last tick.
    pub fn torques(&self) -> &[f64] {
        &self.tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{JointLimits, PdGains};

    fn joints(n: usize) -> Vec<JointConfig> {
        (0..n)
            .map(|i| JointConfig {
                name: format!("j{i}"),
                gains: PdGains { kp: 60.0, kd: 1.5 },
                limits: JointLimits { q_min: -2.0, q_max: 2.0, tau_max: 40.0, rate_max: 10.0 },
            })
            .collect()
    }

    #[test]
    fn the_paper_runs_16_ticks_per_policy_step() {
        assert_eq!(LoopConfig::paper().ticks_per_policy_step().unwrap(), 16);
        let l = MultiRateLoop::new(&LoopConfig::paper(), &joints(12)).unwrap();
        assert_eq!((l.dof(), l.ticks_per_policy_step()), (12, 16));
        let c = LoopConfig { policy_hz: 50.0, pd_hz: 1000.0, ..LoopConfig::paper() };
        assert_eq!(c.ticks_per_policy_step().unwrap(), 20);
    }

    #[test]
    fn a_non_integer_rate_ratio_is_rejected() {
        let c = LoopConfig { policy_hz: 30.0, ..LoopConfig::paper() };
        let err = c.ticks_per_policy_step().unwrap_err().to_string();
        assert!(err.contains("pd_hz") && err.contains("400") && err.contains("integer multiple"), "{err}");
        let c = LoopConfig { policy_hz: 800.0, ..LoopConfig::paper() };
        assert!(c.validate().is_err(), "a policy faster than the PD loop");
        let c = LoopConfig { policy_hz: 0.0, ..LoopConfig::paper() };
        assert!(c.validate().unwrap_err().to_string().contains("policy_hz"));
    }

    #[test]
    fn filters_are_validated_at_the_pd_rate() {
        let c = LoopConfig { action_filter: FilterConfig { order: 2, cutoff_hz: 250.0 }, ..LoopConfig::paper() };
        assert!(c.validate().unwrap_err().to_string().contains("action_filter.cutoff_hz"));
    }

    #[test]
    fn bad_actions_are_refused_and_the_old_one_kept() {
        let mut l = MultiRateLoop::new(&LoopConfig::paper(), &joints(2)).unwrap();
        l.set_action(&[0.5, 0.1]).unwrap();
        assert!(matches!(l.set_action(&[0.5]), Err(PdError::Length { .. })));
        assert!(matches!(l.set_action(&[f64::NAN, 0.0]), Err(PdError::NonFiniteAction { joint: 0, .. })));
        assert_eq!(l.action, [0.5, 0.1]);
    }
}
