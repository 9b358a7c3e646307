//! The weighted reward of eq. 10: `r_t = sum_i w_i r_i` over named terms.

use crate::RewardError;
use crate::kernel::{indicator, rbf_one_sided, rbf_vec};

/// How a term turns its input into `r_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kernel {
    /// Eq. 11 on `x_d - x`; `kappa` from [`crate::kappa_from_tolerance`], in 1/unit^2.
    Rbf { kappa: f64 },
    /// Eq. 11 on the component-wise `max(x_d - x, 0)` (section 5.3.2).
    OneSidedRbf { kappa: f64 },
    /// 1 when a condition holds, 0 otherwise (contact terms).
    Indicator,
}

/// One named term `w_i r_i` of eq. 10.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub(crate) name: String,
    pub(crate) weight: f64,
    pub(crate) kernel: Kernel,
    /// Index of the term whose `r_j` multiplies this term's `r_i` (see
    /// [`Term::gate`]); validated to be an ungated term.
    pub(crate) gate: Option<usize>,
}

impl Term {
    pub fn name(&self) -> &str {
        &self.name
    }

    /// `w_i`, >= 0.
    pub fn weight(&self) -> f64 {
        self.weight
    }

    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The gating term: this term pays `r_i r_j`, so it counts only as far as
    /// term `j` is met (gait recovery: being level and still is worth little
    /// while lying on the ground). Beyond eq. 10, which is a plain sum.
    pub fn gate(&self) -> Option<usize> {
        self.gate
    }
}

/// What the environment measured for one term.
#[derive(Debug, Clone, Copy)]
pub enum TermInput<'a> {
    /// Desired value `x_d` and current value `x` of an RBF term, of equal length.
    Residual { desired: &'a [f64], current: &'a [f64] },
    /// Whether an indicator term's condition holds.
    Indicator(bool),
}

/// Eq. 10: a weighted sum of named terms. Built from a validated
/// [`crate::TermSpec`] list, so every weight is >= 0 and every `kappa` > 0.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightedReward {
    pub(crate) terms: Vec<Term>,
}

impl WeightedReward {
    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    pub fn len(&self) -> usize {
        self.terms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    /// Position of the term `name`, to fill the input slice in term order.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.terms.iter().position(|t| t.name == name)
    }

    /// The largest total: `sum_i w_i`, reached when every `r_i = 1`.
    pub fn max_total(&self) -> f64 {
        self.terms.iter().map(|t| t.weight).sum()
    }

    /// Evaluates eq. 10. `inputs[i]` is the input of `terms()[i]`; each `r_i`
    /// (unweighted, in [0, 1]) is written to `values[i]`, and `sum_i w_i r_i`
    /// is returned. Does not allocate unless it fails.
    pub fn evaluate(&self, inputs: &[TermInput<'_>], values: &mut [f64]) -> Result<f64, RewardError> {
        let n = self.terms.len();
        if inputs.len() != n {
            return Err(RewardError::InputCount { what: "term inputs", expected: n, found: inputs.len() });
        }
        if values.len() != n {
            return Err(RewardError::InputCount { what: "term values", expected: n, found: values.len() });
        }
        for ((term, input), value) in self.terms.iter().zip(inputs).zip(values.iter_mut()) {
            *value = term.value(input)?;
        }
        // Gates are ungated terms (validated), so one pass sees final values.
        let mut total = 0.0;
        for i in 0..n {
            if let Some(j) = self.terms[i].gate {
                values[i] *= values[j];
            }
            total += self.terms[i].weight * values[i];
        }
        Ok(total)
    }
}

impl Term {
    fn value(&self, input: &TermInput<'_>) -> Result<f64, RewardError> {
        match (self.kernel, *input) {
            (Kernel::Rbf { kappa }, TermInput::Residual { desired, current }) => {
                self.check_lengths(desired, current)?;
                Ok(rbf_vec(desired, current, kappa))
            }
            (Kernel::OneSidedRbf { kappa }, TermInput::Residual { desired, current }) => {
                self.check_lengths(desired, current)?;
                Ok(rbf_one_sided(desired, current, kappa))
            }
            (Kernel::Indicator, TermInput::Indicator(holds)) => Ok(indicator(holds)),
            (Kernel::Indicator, TermInput::Residual { .. }) => {
                Err(RewardError::InputKind { term: self.name.clone(), expected: "indicator" })
            }
            (_, TermInput::Indicator(_)) => {
                Err(RewardError::InputKind { term: self.name.clone(), expected: "residual" })
            }
        }
    }

    fn check_lengths(&self, desired: &[f64], current: &[f64]) -> Result<(), RewardError> {
        if desired.len() == current.len() {
            Ok(())
        } else {
            Err(RewardError::ResidualLength { term: self.name.clone(), desired: desired.len(), current: current.len() })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kappa_from_tolerance;
    use crate::kernel::rbf;
    use proptest::prelude::*;

    fn term(name: &str, weight: f64, kernel: Kernel) -> Term {
        Term { name: name.into(), weight, kernel, gate: None }
    }

    #[test]
    fn total_is_the_weighted_sum_of_the_terms() {
        let reward = WeightedReward {
            terms: vec![
                term("height", 5.0, Kernel::Rbf { kappa: 2.0 }),
                term("pitch", 3.0, Kernel::OneSidedRbf { kappa: 1.0 }),
                term("contact", 1.0, Kernel::Indicator),
            ],
        };
        let mut values = [0.0; 3];
        let total = reward
            .evaluate(
                &[
                    TermInput::Residual { desired: &[0.5], current: &[0.0] },
                    TermInput::Residual { desired: &[0.8], current: &[0.6] },
                    TermInput::Indicator(true),
                ],
                &mut values,
            )
            .unwrap();
        let expected = [(-0.5f64).exp(), (-0.04f64).exp(), 1.0];
        for (v, e) in values.iter().zip(expected) {
            assert!((v - e).abs() < 1e-15, "{values:?}");
        }
        assert!((total - (5.0 * expected[0] + 3.0 * expected[1] + 1.0)).abs() < 1e-12);
        assert_eq!(reward.max_total(), 9.0);
        assert_eq!(reward.index_of("pitch"), Some(1));
    }

    #[test]
    fn a_gated_term_pays_in_proportion_to_its_gate() {
        let kappa = kappa_from_tolerance(0.5, 1e-3);
        let mut level = term("gravity", 10.0, Kernel::Rbf { kappa });
        level.gate = Some(1);
        let reward = WeightedReward { terms: vec![level, term("z_pos", 5.0, Kernel::Rbf { kappa })] };
        let mut values = [0.0; 2];
        let eval = |height: f64, values: &mut [f64; 2]| {
            let inputs = [
                TermInput::Residual { desired: &[0.0], current: &[0.0] },
                TermInput::Residual { desired: &[0.5], current: std::slice::from_ref(&height) },
            ];
            reward.evaluate(&inputs, values).unwrap()
        };
        // Level and at height: both full. Level but lying low: the gate takes the level term down with it.
        assert!((eval(0.5, &mut values) - 15.0).abs() < 1e-12);
        let low = eval(0.2, &mut values);
        let gate = rbf(0.5, 0.2, kappa);
        assert!((values[0] - gate).abs() < 1e-15 && (values[1] - gate).abs() < 1e-15, "{values:?}");
        assert!((low - 15.0 * gate).abs() < 1e-12, "{low}");
    }

    #[test]
    fn wrong_inputs_are_errors_naming_the_term() {
        let reward = WeightedReward {
            terms: vec![term("height", 1.0, Kernel::Rbf { kappa: 2.0 }), term("contact", 1.0, Kernel::Indicator)],
        };
        let mut values = [0.0; 2];
        let short = reward.evaluate(&[TermInput::Indicator(true)], &mut values).unwrap_err();
        assert!(matches!(short, RewardError::InputCount { expected: 2, found: 1, .. }), "{short}");
        let swapped = reward
            .evaluate(
                &[TermInput::Indicator(true), TermInput::Residual { desired: &[0.0], current: &[0.0] }],
                &mut values,
            )
            .unwrap_err();
        assert!(swapped.to_string().contains("`height`"), "{swapped}");
        let lengths = reward
            .evaluate(
                &[TermInput::Residual { desired: &[0.0, 1.0], current: &[0.0] }, TermInput::Indicator(false)],
                &mut values,
            )
            .unwrap_err();
        assert!(matches!(lengths, RewardError::ResidualLength { desired: 2, current: 1, .. }), "{lengths}");
    }

    fn arb_kernel() -> impl Strategy<Value = Kernel> {
        prop_oneof![
            (1e-3..1e2f64).prop_map(|tol| Kernel::Rbf { kappa: kappa_from_tolerance(tol, 1e-3) }),
            (1e-3..1e2f64).prop_map(|tol| Kernel::OneSidedRbf { kappa: kappa_from_tolerance(tol, 1e-3) }),
            Just(Kernel::Indicator),
        ]
    }

    proptest! {
        #[test]
        fn total_lies_between_zero_and_the_sum_of_weights(
            spec in prop::collection::vec((0.0..10.0f64, arb_kernel(), -1e2..1e2f64, -1e2..1e2f64, any::<bool>()), 1..10),
        ) {
            let reward = WeightedReward {
                terms: spec.iter().enumerate().map(|(i, (w, k, ..))| term(&format!("t{i}"), *w, *k)).collect(),
            };
            let desired: Vec<[f64; 1]> = spec.iter().map(|s| [s.2]).collect();
            let current: Vec<[f64; 1]> = spec.iter().map(|s| [s.3]).collect();
            let inputs: Vec<TermInput<'_>> = spec
                .iter()
                .enumerate()
                .map(|(i, s)| match s.1 {
                    Kernel::Indicator => TermInput::Indicator(s.4),
                    _ => TermInput::Residual { desired: &desired[i], current: &current[i] },
                })
                .collect();
            let mut values = vec![0.0; spec.len()];
            let total = reward.evaluate(&inputs, &mut values).unwrap();
            prop_assert!(total >= 0.0 && total <= reward.max_total() * (1.0 + 1e-12), "{total} vs {}", reward.max_total());
            for (v, s) in values.iter().zip(&spec) {
                match s.1 {
                    Kernel::Indicator => prop_assert!(*v == 0.0 || *v == 1.0),
                    _ => prop_assert!(*v > 0.0 && *v <= 1.0, "r = {v}"),
                }
            }
        }
    }
}
