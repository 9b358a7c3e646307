//! The joint impedance law of eq. 1, run at 400 Hz.

use crate::{JointConfig, PdError, PdGains};

/// Eq. 1 for one joint, before clamping: `tau = K_P (q_d - q) - K_D qdot`, N m.
#[inline]
pub fn pd_torque(gains: PdGains, q_d: f64, q: f64, qdot: f64) -> f64 {
    gains.kp * (q_d - q) - gains.kd * qdot
}

/// Eq. 1 for every joint, with each torque clamped to `+-tau_max`.
///
/// The damping acts on the measured velocity, not on the error's rate, so a
/// step in the target gives no derivative kick.
#[derive(Debug, Clone, PartialEq)]
pub struct PdController {
    gains: Vec<PdGains>,
    tau_max: Vec<f64>,
}

impl PdController {
    pub fn new(joints: &[JointConfig]) -> Result<Self, PdError> {
        for (i, j) in joints.iter().enumerate() {
            j.validate(i)?;
        }
        Ok(Self {
            gains: joints.iter().map(|j| j.gains).collect(),
            tau_max: joints.iter().map(|j| j.limits.tau_max).collect(),
        })
    }

    pub fn dof(&self) -> usize {
        self.gains.len()
    }

    pub fn gains(&self) -> &[PdGains] {
        &self.gains
    }

    /// Writes the clamped torques of eq. 1 (N m) to `tau`. Does not allocate.
    ///
    /// # Panics
    /// If a slice's length is not [`PdController::dof`].
    #[inline]
    pub fn torques(&self, q_d: &[f64], q: &[f64], qdot: &[f64], tau: &mut [f64]) {
        let n = self.dof();
        assert!(q_d.len() == n && q.len() == n && qdot.len() == n && tau.len() == n, "PdController: length mismatch");
        for i in 0..n {
            let t = pd_torque(self.gains[i], q_d[i], q[i], qdot[i]);
            tau[i] = t.clamp(-self.tau_max[i], self.tau_max[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::JointLimits;

    fn joint(kp: f64, kd: f64, tau_max: f64) -> JointConfig {
        JointConfig {
            name: "j".into(),
            gains: PdGains { kp, kd },
            limits: JointLimits { q_min: -3.0, q_max: 3.0, tau_max, rate_max: 10.0 },
        }
    }

    #[test]
    fn torque_is_eq_1() {
        let g = PdGains { kp: 50.0, kd: 2.0 };
        assert_eq!(pd_torque(g, 0.3, 0.1, 1.5), 50.0 * 0.2 - 2.0 * 1.5);
        assert_eq!(pd_torque(g, 0.1, 0.3, -1.0), 50.0 * -0.2 + 2.0);
    }

    #[test]
    fn torques_are_clamped_per_joint() {
        let pd =
            PdController::new(&[joint(100.0, 1.0, 40.0), joint(100.0, 1.0, 10.0), joint(10.0, 0.0, 40.0)]).unwrap();
        let mut tau = [0.0; 3];
        pd.torques(&[1.0, -1.0, 0.5], &[0.0, 0.0, 0.0], &[0.0, 0.0, 0.0], &mut tau);
        assert_eq!(tau, [40.0, -10.0, 5.0]);
    }

    #[test]
    fn invalid_gains_are_rejected() {
        let err = PdController::new(&[joint(100.0, 1.0, 40.0), joint(-1.0, 1.0, 40.0)]).unwrap_err();
        assert!(err.to_string().contains("joints[1]"), "{err}");
    }
}
