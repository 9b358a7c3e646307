//! Action shaping (section 3.1): policy targets are low-pass filtered and
//! limited to what the actuators can execute.

use crate::{Butterworth, FilterBank, JointConfig, PdError};

/// Turns raw policy targets into executable joint position targets, once per
/// PD tick: low-pass filter, then a rate limit, then the position limits.
///
/// Filtering at the PD rate turns the policy's 25 Hz steps into smooth
/// references; the rate limit `rate_max / tick_hz` per tick bounds what the
/// filter still passes to the actuators' tracking bandwidth. Clamping last keeps
/// both limits: the previous target is inside the position range, and clamping
/// towards that range never lengthens a step.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionShaper {
    filter: FilterBank,
    q_min: Vec<f64>,
    q_max: Vec<f64>,
    /// Largest change per tick, rad.
    max_step: Vec<f64>,
    previous: Vec<f64>,
}

impl ActionShaper {
    /// A shaper for `joints` called at `tick_hz`; `filter` must be designed for
    /// that rate. Starts at rest at 0 rad (clamped into range): call
    /// [`ActionShaper::reset`] with the measured pose first.
    pub fn new(filter: &Butterworth, joints: &[JointConfig], tick_hz: f64) -> Result<Self, PdError> {
        for (i, j) in joints.iter().enumerate() {
            j.validate(i)?;
        }
        if !(tick_hz.is_finite() && tick_hz > 0.0) {
            return Err(PdError::invalid("tick_hz", tick_hz, "must be finite and > 0"));
        }
        if (filter.sample_rate_hz() - tick_hz).abs() > 1e-9 * tick_hz {
            return Err(PdError::invalid("action filter sample rate", filter.sample_rate_hz(), "must equal tick_hz"));
        }
        let q_min: Vec<f64> = joints.iter().map(|j| j.limits.q_min).collect();
        let q_max: Vec<f64> = joints.iter().map(|j| j.limits.q_max).collect();
        let previous = q_min.iter().zip(&q_max).map(|(lo, hi)| 0.0f64.clamp(*lo, *hi)).collect();
        let mut shaper = Self {
            filter: FilterBank::new(filter, joints.len()),
            max_step: joints.iter().map(|j| j.limits.rate_max / tick_hz).collect(),
            q_min,
            q_max,
            previous,
        };
        let start = shaper.previous.clone();
        shaper.reset(&start);
        Ok(shaper)
    }

    pub fn dof(&self) -> usize {
        self.previous.len()
    }

    /// Holds the pose `q` (clamped into range): the filter sits at steady state
    /// there, so shaping the target `q` gives `q` with no transient.
    ///
    /// # Panics
    /// If `q.len()` is not [`ActionShaper::dof`].
    pub fn reset(&mut self, q: &[f64]) {
        assert_eq!(q.len(), self.dof(), "ActionShaper::reset: wrong joint count");
        for ((p, &v), (lo, hi)) in self.previous.iter_mut().zip(q).zip(self.q_min.iter().zip(&self.q_max)) {
            *p = v.clamp(*lo, *hi);
        }
        self.filter.reset(&self.previous);
    }

    /// Shapes one tick's `target` into `out` (rad). Does not allocate.
    ///
    /// # Panics
    /// If a slice's length is not [`ActionShaper::dof`].
    #[inline]
    pub fn shape(&mut self, target: &[f64], out: &mut [f64]) {
        self.filter.filter(target, out);
        let limits = self.max_step.iter().zip(self.q_min.iter().zip(&self.q_max));
        for ((o, prev), (&max_step, (&lo, &hi))) in out.iter_mut().zip(self.previous.iter_mut()).zip(limits) {
            let step = (*o - *prev).clamp(-max_step, max_step);
            *o = (*prev + step).clamp(lo, hi);
            *prev = *o;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FilterConfig, JointLimits, PdGains};

    fn joint(q_min: f64, q_max: f64, rate_max: f64) -> JointConfig {
        JointConfig {
            name: "j".into(),
            gains: PdGains { kp: 50.0, kd: 1.0 },
            limits: JointLimits { q_min, q_max, tau_max: 40.0, rate_max },
        }
    }

    fn shaper(joints: &[JointConfig], cutoff_hz: f64) -> ActionShaper {
        let filter = Butterworth::low_pass(FilterConfig { order: 2, cutoff_hz }, 400.0).unwrap();
        ActionShaper::new(&filter, joints, 400.0).unwrap()
    }

    #[test]
    fn steps_are_smoothed_rate_limited_and_clamped() {
        let mut s = shaper(&[joint(-1.0, 1.0, 4.0), joint(-1.0, 0.5, 1000.0)], 10.0);
        s.reset(&[0.0, 0.0]);
        let mut out = [0.0; 2];
        let mut prev = [0.0; 2];
        let mut max_rate = [0.0f64; 2];
        for _ in 0..800 {
            s.shape(&[0.8, 0.9], &mut out);
            for i in 0..2 {
                max_rate[i] = max_rate[i].max((out[i] - prev[i]).abs() * 400.0);
            }
            prev = out;
            assert!(out[1] <= 0.5, "position limit");
        }
        assert!(max_rate[0] <= 4.0 + 1e-9 && max_rate[0] > 3.9, "joint 0 moved at most 4 rad/s: {}", max_rate[0]);
        assert!((out[0] - 0.8).abs() < 1e-6, "joint 0 reaches its target: {}", out[0]);
        assert_eq!(out[1], 0.5);
    }

    #[test]
    fn the_filter_smooths_a_step_when_the_rate_limit_is_loose() {
        let mut s = shaper(&[joint(-3.0, 3.0, 1e6)], 10.0);
        s.reset(&[0.0]);
        let mut out = [0.0];
        s.shape(&[1.0], &mut out);
        // First output of the 10 Hz second-order filter on a unit step is b0.
        assert!(out[0] > 0.0 && out[0] < 0.01, "{}", out[0]);
    }

    #[test]
    fn reset_holds_the_pose_without_transient() {
        let mut s = shaper(&[joint(-1.0, 1.0, 4.0), joint(-1.0, 1.0, 4.0)], 5.0);
        s.reset(&[0.3, -2.0]);
        let mut out = [0.0; 2];
        for _ in 0..100 {
            s.shape(&[0.3, -1.0], &mut out);
            assert!((out[0] - 0.3).abs() < 1e-12 && (out[1] + 1.0).abs() < 1e-12, "{out:?}");
        }
    }

    #[test]
    fn the_filter_rate_must_be_the_tick_rate() {
        let filter = Butterworth::low_pass(FilterConfig { order: 1, cutoff_hz: 5.0 }, 25.0).unwrap();
        assert!(ActionShaper::new(&filter, &[joint(-1.0, 1.0, 1.0)], 400.0).is_err());
    }
}
