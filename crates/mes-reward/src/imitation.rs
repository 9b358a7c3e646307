//! The imitation reward of eq. 13: how closely the robot follows a reference
//! frame of the demonstrated motion (section 3.3).

use crate::RewardError;
use crate::kernel::{contacts_match, rbf_of_squared_norm};

/// Eq. 13: `r_imitation = w_q r_q + w_qdot r_qdot + w_eef r_eef + w_contact r_contact`.
///
/// `r_q`, `r_qdot` and `r_eef` are Gaussian RBFs (eq. 11) on the whole joint
/// position, joint velocity and relative end-effector position vectors; the
/// widths are `kappa`s (1/rad^2, s^2/rad^2, 1/m^2) from tolerances on the
/// vectors' norms. `r_contact` is 1 when every foot's contact matches the
/// reference and 0 otherwise. Built from a validated [`crate::ImitationSpec`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImitationReward {
    pub(crate) w_q: f64,
    pub(crate) kappa_q: f64,
    pub(crate) w_qdot: f64,
    pub(crate) kappa_qdot: f64,
    pub(crate) w_eef: f64,
    pub(crate) kappa_eef: f64,
    pub(crate) w_contact: f64,
}

/// One frame of the reference motion and the robot's matching state.
#[derive(Debug, Clone, Copy)]
pub struct ImitationInputs<'a> {
    /// Reference and measured joint positions, rad.
    pub q_ref: &'a [f64],
    pub q: &'a [f64],
    /// Reference and measured joint velocities, rad/s.
    pub qdot_ref: &'a [f64],
    pub qdot: &'a [f64],
    /// Reference and measured end-effector positions relative to the base,
    /// flattened (x, y, z per foot), m.
    pub eef_ref: &'a [f64],
    pub eef: &'a [f64],
    /// Reference and measured foot contact states.
    pub contact_ref: &'a [bool],
    pub contact: &'a [bool],
}

/// The unweighted sub-rewards of eq. 13 and their weighted sum.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImitationTerms {
    /// `r_imitation`.
    pub total: f64,
    pub q: f64,
    pub qdot: f64,
    pub eef: f64,
    pub contact: f64,
}

/// Names of the sub-rewards in logs and errors, in [`ImitationTerms`] order.
pub(crate) const SUB_REWARD_NAMES: [&str; 4] = ["imitation.q", "imitation.qdot", "imitation.eef", "imitation.contact"];

impl ImitationReward {
    /// `[w_q, w_qdot, w_eef, w_contact]` of eq. 13.
    pub fn weights(&self) -> [f64; 4] {
        [self.w_q, self.w_qdot, self.w_eef, self.w_contact]
    }

    /// The largest `r_imitation`: `w_q + w_qdot + w_eef + w_contact`.
    pub fn max_total(&self) -> f64 {
        self.w_q + self.w_qdot + self.w_eef + self.w_contact
    }

    /// Evaluates eq. 13. Does not allocate unless it fails.
    pub fn evaluate(&self, inputs: &ImitationInputs<'_>) -> Result<ImitationTerms, RewardError> {
        let [name_q, name_qdot, name_eef, name_contact] = SUB_REWARD_NAMES;
        let q = rbf_of_squared_norm(squared_distance(name_q, inputs.q_ref, inputs.q)?, self.kappa_q);
        let qdot = rbf_of_squared_norm(squared_distance(name_qdot, inputs.qdot_ref, inputs.qdot)?, self.kappa_qdot);
        let eef = rbf_of_squared_norm(squared_distance(name_eef, inputs.eef_ref, inputs.eef)?, self.kappa_eef);
        if inputs.contact_ref.len() != inputs.contact.len() {
            return Err(RewardError::ResidualLength {
                term: name_contact.into(),
                desired: inputs.contact_ref.len(),
                current: inputs.contact.len(),
            });
        }
        let contact = contacts_match(inputs.contact_ref, inputs.contact);
        let total = self.w_q * q + self.w_qdot * qdot + self.w_eef * eef + self.w_contact * contact;
        Ok(ImitationTerms { total, q, qdot, eef, contact })
    }
}

fn squared_distance(term: &str, desired: &[f64], current: &[f64]) -> Result<f64, RewardError> {
    if desired.len() != current.len() {
        return Err(RewardError::ResidualLength { term: term.into(), desired: desired.len(), current: current.len() });
    }
    Ok(desired.iter().zip(current).map(|(d, c)| (d - c) * (d - c)).sum())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reward() -> ImitationReward {
        ImitationReward {
            w_q: 0.5,
            kappa_q: 2.0,
            w_qdot: 0.2,
            kappa_qdot: 0.1,
            w_eef: 0.25,
            kappa_eef: 10.0,
            w_contact: 0.05,
        }
    }

    #[test]
    fn sub_rewards_follow_eq_13() {
        let inputs = ImitationInputs {
            q_ref: &[0.1, 0.2],
            q: &[0.1, 0.7],
            qdot_ref: &[1.0, 0.0],
            qdot: &[0.0, 2.0],
            eef_ref: &[0.3, 0.0, -0.4],
            eef: &[0.3, 0.1, -0.4],
            contact_ref: &[true, false, false, true],
            contact: &[true, false, false, true],
        };
        let t = reward().evaluate(&inputs).unwrap();
        let (q, qdot, eef) = ((-2.0 * 0.25f64).exp(), (-0.1 * 5.0f64).exp(), (-10.0 * 0.01f64).exp());
        assert!((t.q - q).abs() < 1e-15 && (t.qdot - qdot).abs() < 1e-15 && (t.eef - eef).abs() < 1e-14, "{t:?}");
        assert_eq!(t.contact, 1.0);
        assert!((t.total - (0.5 * q + 0.2 * qdot + 0.25 * eef + 0.05)).abs() < 1e-14);
        let one_foot_off = ImitationInputs { contact: &[true, false, true, true], ..inputs };
        assert_eq!(reward().evaluate(&one_foot_off).unwrap().contact, 0.0);
    }

    #[test]
    fn perfect_imitation_reaches_the_sum_of_weights() {
        let inputs = ImitationInputs {
            q_ref: &[0.3; 12],
            q: &[0.3; 12],
            qdot_ref: &[0.0; 12],
            qdot: &[0.0; 12],
            eef_ref: &[0.1; 12],
            eef: &[0.1; 12],
            contact_ref: &[true; 4],
            contact: &[true; 4],
        };
        let t = reward().evaluate(&inputs).unwrap();
        assert!((t.total - reward().max_total()).abs() < 1e-15);
    }

    #[test]
    fn mismatched_lengths_name_the_sub_reward() {
        let inputs = ImitationInputs {
            q_ref: &[0.0; 12],
            q: &[0.0; 12],
            qdot_ref: &[0.0; 12],
            qdot: &[0.0; 11],
            eef_ref: &[],
            eef: &[],
            contact_ref: &[],
            contact: &[],
        };
        let err = reward().evaluate(&inputs).unwrap_err();
        assert!(err.to_string().contains("imitation.qdot"), "{err}");
    }
}
