//! Per-joint PD gains and limits.

use serde::{Deserialize, Serialize};

use crate::PdError;

/// The gains of one joint's PD law (eq. 1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PdGains {
    /// `K_P`, N m/rad, >= 0; typically 40 to 150 for a 40 N m quadruped joint.
    pub kp: f64,
    /// `K_D`, N m s/rad, >= 0; typically 0.5 to 5.
    pub kd: f64,
}

/// What one joint's actuator can do.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Lowest target position, rad; e.g. -0.8 for a hip abduction joint.
    pub q_min: f64,
    /// Highest target position, rad, > `q_min`.
    pub q_max: f64,
    /// Torque bound, `|tau| <= tau_max`, N m, > 0; 40 nominal (Table 1).
    pub tau_max: f64,
    /// Fastest target change, rad/s, > 0, matched to the actuator's tracking
    /// bandwidth (section 3.1); typically 5 to 20.
    pub rate_max: f64,
}

/// One actuated joint: its name (for errors and logs), gains and limits.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    pub name: String,
    pub gains: PdGains,
    pub limits: JointLimits,
}

impl JointConfig {
    /// Checks every range; `index` places the joint in error messages.
    pub fn validate(&self, index: usize) -> Result<(), PdError> {
        let field = |f: &str| format!("joints[{index}] ({}).{f}", self.name);
        let non_negative = |f: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(PdError::invalid(field(f), v, "must be finite and >= 0"))
            }
        };
        let positive = |f: &str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(PdError::invalid(field(f), v, "must be finite and > 0")) }
        };
        non_negative("gains.kp", self.gains.kp)?;
        non_negative("gains.kd", self.gains.kd)?;
        let JointLimits { q_min, q_max, tau_max, rate_max } = self.limits;
        if !q_min.is_finite() {
            return Err(PdError::invalid(field("limits.q_min"), q_min, "must be finite"));
        }
        if !(q_max.is_finite() && q_max > q_min) {
            return Err(PdError::invalid(field("limits.q_max"), q_max, "must be finite and > q_min"));
        }
        positive("limits.tau_max", tau_max)?;
        positive("limits.rate_max", rate_max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knee() -> JointConfig {
        JointConfig {
            name: "FL_knee".into(),
            gains: PdGains { kp: 80.0, kd: 2.0 },
            limits: JointLimits { q_min: -2.6, q_max: -0.5, tau_max: 40.0, rate_max: 10.0 },
        }
    }

    #[test]
    fn a_sane_joint_validates() {
        knee().validate(0).unwrap();
    }

    #[test]
    fn errors_name_the_joint_field_and_value() {
        let mut j = knee();
        j.gains.kd = -0.5;
        let err = j.validate(3).unwrap_err().to_string();
        assert!(err.contains("joints[3] (FL_knee).gains.kd") && err.contains("-0.5"), "{err}");
        let mut j = knee();
        j.limits.q_max = -3.0;
        assert!(j.validate(0).unwrap_err().to_string().contains("limits.q_max"));
        let mut j = knee();
        j.limits.tau_max = 0.0;
        assert!(j.validate(0).unwrap_err().to_string().contains("limits.tau_max"));
        let mut j = knee();
        j.limits.rate_max = f64::NAN;
        assert!(j.validate(0).unwrap_err().to_string().contains("NaN"));
    }
}
