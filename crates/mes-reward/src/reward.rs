//! The full reward of eq. 12: `r_t = w_task r_task + w_imitation r_imitation`.

use std::path::Path;

use crate::imitation::SUB_REWARD_NAMES;
use crate::{ImitationInputs, ImitationReward, ImitationTerms, RewardError, RewardSpec, TermInput, WeightedReward};

/// Eq. 12. The task part is a [`WeightedReward`] (eq. 10); the imitation part
/// (eq. 13) is optional: without it the reward is `w_task r_task`, as for the
/// gait recovery and standing experts of Table 2. Normalised (the default,
/// [`crate::RewardSpec::normalise`]), each part is divided by its weight sum:
/// `r_t = w_task r_task / sum_i w_i + w_imitation r_imitation / sum_k w_k`.
#[derive(Debug, Clone, PartialEq)]
pub struct Reward {
    pub(crate) name: String,
    pub(crate) task_weight: f64,
    /// Whether each part is divided by its weight sum.
    pub(crate) normalise: bool,
    pub(crate) task: WeightedReward,
    pub(crate) imitation: Option<(f64, ImitationReward)>,
    /// Names of [`Reward::log_entries`], built once so logging does not allocate.
    pub(crate) log_names: Vec<String>,
}

/// Every part of one evaluation, for training logs. Make one with
/// [`Reward::breakdown`] and reuse it.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardBreakdown {
    /// `r_t` of eq. 12.
    pub total: f64,
    /// `r_task`, the weighted sum of eq. 10.
    pub task: f64,
    /// The unweighted `r_i` of each task term, in term order.
    pub task_terms: Vec<f64>,
    /// The imitation sub-rewards, when the reward has an imitation part.
    pub imitation: Option<ImitationTerms>,
}

impl Reward {
    /// Reads, validates and builds the reward spec in the TOML file `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, RewardError> {
        let path = path.as_ref();
        let text =
            std::fs::read_to_string(path).map_err(|source| RewardError::Io { file: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses, validates and builds a reward spec; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, RewardError> {
        Self::from_spec(&RewardSpec::from_toml_str(text, file)?, file)
    }

    /// Validates and builds `spec`; `file` names it in errors.
    pub fn from_spec(spec: &RewardSpec, file: &Path) -> Result<Self, RewardError> {
        spec.validate(file)?;
        Ok(spec.build())
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// `w_task` of eq. 12.
    pub fn task_weight(&self) -> f64 {
        self.task_weight
    }

    /// The task reward of eq. 10; its term order is the order of the task inputs.
    pub fn task(&self) -> &WeightedReward {
        &self.task
    }

    /// `w_imitation` and the imitation reward of eq. 13, if any.
    pub fn imitation(&self) -> Option<(f64, &ImitationReward)> {
        self.imitation.as_ref().map(|(w, r)| (*w, r))
    }

    /// The factor on `r_task` (`sum_i w_i r_i`) in `r_t`: `w_task`, over
    /// `sum_i w_i` when normalised.
    pub fn task_scale(&self) -> f64 {
        if self.normalise { self.task_weight / self.task.max_total() } else { self.task_weight }
    }

    /// The factor on `r_imitation` in `r_t`: `w_imitation`, over
    /// `w_q + w_qdot + w_eef + w_contact` when normalised; 0 without imitation.
    pub fn imitation_scale(&self) -> f64 {
        self.imitation.as_ref().map_or(0.0, |(w, r)| if self.normalise { w / r.max_total() } else { *w })
    }

    /// The largest `r_t`: `w_task + w_imitation` when normalised, else
    /// `w_task sum_i w_i + w_imitation (w_q + w_qdot + w_eef + w_contact)`.
    pub fn max_total(&self) -> f64 {
        self.task_scale() * self.task.max_total()
            + self.imitation.as_ref().map_or(0.0, |(_, r)| self.imitation_scale() * r.max_total())
    }

    /// A breakdown of the right shape for [`Reward::evaluate`].
    pub fn breakdown(&self) -> RewardBreakdown {
        RewardBreakdown {
            total: 0.0,
            task: 0.0,
            task_terms: vec![0.0; self.task.len()],
            imitation: self.imitation.as_ref().map(|_| ImitationTerms::default()),
        }
    }

    /// Evaluates eq. 12 into `out` and returns `r_t`. `task[i]` is the input of
    /// `self.task().terms()[i]`; `imitation` must be given exactly when the
    /// reward has an imitation part. Does not allocate unless it fails.
    pub fn evaluate(
        &self,
        task: &[TermInput<'_>],
        imitation: Option<&ImitationInputs<'_>>,
        out: &mut RewardBreakdown,
    ) -> Result<f64, RewardError> {
        out.task = self.task.evaluate(task, &mut out.task_terms)?;
        out.total = self.task_scale() * out.task;
        out.imitation = match (&self.imitation, imitation) {
            (Some((_, reward)), Some(inputs)) => {
                let terms = reward.evaluate(inputs)?;
                out.total += self.imitation_scale() * terms.total;
                Some(terms)
            }
            (None, None) => None,
            (Some(_), None) => {
                return Err(RewardError::Imitation { reward: self.name.clone(), reason: "imitation inputs missing" });
            }
            (None, Some(_)) => {
                return Err(RewardError::Imitation {
                    reward: self.name.clone(),
                    reason: "imitation inputs given to a reward without imitation part",
                });
            }
        };
        Ok(out.total)
    }

    /// `(name, value)` of every part of `b`, for logs: `total`, `task`, each task
    /// term as `task.<name>` (unweighted `r_i`), then `imitation` and
    /// `imitation.q`, `.qdot`, `.eef`, `.contact` when present.
    pub fn log_entries<'a>(&'a self, b: &'a RewardBreakdown) -> impl Iterator<Item = (&'a str, f64)> + 'a {
        let imitation = b.imitation.into_iter().flat_map(|t| [t.total, t.q, t.qdot, t.eef, t.contact]);
        let values = [b.total, b.task].into_iter().chain(b.task_terms.iter().copied()).chain(imitation);
        self.log_names.iter().map(String::as_str).zip(values)
    }
}

/// The names [`Reward::log_entries`] reports, in order.
pub(crate) fn log_names(task: &WeightedReward, with_imitation: bool) -> Vec<String> {
    let mut names = vec!["total".to_owned(), "task".to_owned()];
    names.extend(task.terms().iter().map(|t| format!("task.{}", t.name())));
    if with_imitation {
        names.push("imitation".to_owned());
        names.extend(SUB_REWARD_NAMES.iter().map(|n| (*n).to_owned()));
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const LOCO: &str = r#"
        name = "loco"
        [task]
        weight = 0.3
        [[task.terms]]
        name = "x_vel"
        weight = 6.0
        kernel = "rbf"
        tolerance = 0.5
        [[task.terms]]
        name = "upright"
        weight = 1.0
        kernel = "indicator"
        [imitation]
        weight = 0.7
        q = { weight = 0.5, tolerance = 1.0 }
        qdot = { weight = 0.2, tolerance = 10.0 }
        eef = { weight = 0.25, tolerance = 0.2 }
        contact = { weight = 0.05 }
    "#;

    fn loco() -> Reward {
        Reward::from_toml_str(LOCO, Path::new("loco.toml")).unwrap()
    }

    fn frame<'a>(q: &'a [f64], contact: &'a [bool]) -> ImitationInputs<'a> {
        ImitationInputs {
            q_ref: &[0.0, 0.0],
            q,
            qdot_ref: &[0.0, 0.0],
            qdot: &[0.0, 0.0],
            eef_ref: &[0.0; 3],
            eef: &[0.0; 3],
            contact_ref: &[true, false],
            contact,
        }
    }

    #[test]
    fn total_is_eq_12_and_every_part_is_logged() {
        let reward = loco();
        let mut b = reward.breakdown();
        let task = [TermInput::Residual { desired: &[1.0], current: &[0.5] }, TermInput::Indicator(true)];
        let total = reward.evaluate(&task, Some(&frame(&[0.0, 0.5], &[true, true])), &mut b).unwrap();
        // x_vel at the tolerance gives C = 0.001; q off by 0.5 of a 1.0 tolerance gives C^0.25.
        let r_task = 6.0 * 1e-3 + 1.0;
        let r_q = 1e-3f64.powf(0.25);
        let r_imit = 0.5 * r_q + 0.2 + 0.25;
        assert!((b.task - r_task).abs() < 1e-12, "{b:?}");
        // Normalised: each part over its weight sum (task 7, imitation 1).
        assert!((total - (0.3 * r_task / 7.0 + 0.7 * r_imit)).abs() < 1e-12, "{total}");
        let log: Vec<(&str, f64)> = reward.log_entries(&b).collect();
        let names: Vec<&str> = log.iter().map(|e| e.0).collect();
        assert_eq!(
            names,
            [
                "total",
                "task",
                "task.x_vel",
                "task.upright",
                "imitation",
                "imitation.q",
                "imitation.qdot",
                "imitation.eef",
                "imitation.contact"
            ]
        );
        assert_eq!(log[0].1, total);
        assert!((log[2].1 - 1e-3).abs() < 1e-12);
        assert!((log[5].1 - r_q).abs() < 1e-12);
        assert_eq!(log[8].1, 0.0, "one foot's contact differs from the reference");
    }

    #[test]
    fn normalised_parts_split_the_reward_by_their_weights() {
        let reward = loco();
        assert!((reward.max_total() - 1.0).abs() < 1e-12, "w_task + w_imitation");
        let mut b = reward.breakdown();
        // A perfect task part and no imitation: exactly w_task of the maximum.
        let task = [TermInput::Residual { desired: &[1.0], current: &[1.0] }, TermInput::Indicator(true)];
        let far = frame(&[3.0, 3.0], &[false, true]);
        let far = ImitationInputs { qdot: &[50.0, 50.0], eef: &[9.0; 3], ..far };
        let total = reward.evaluate(&task, Some(&far), &mut b).unwrap();
        assert!((total - 0.3).abs() < 1e-6, "{total}");
        // Unnormalised, the 7-weight task part pays 2.1 against the imitation's 0.7 (the old 16% split).
        let raw =
            Reward::from_toml_str(&LOCO.replace("[task]", "normalise = false\n[task]"), Path::new("raw.toml")).unwrap();
        assert!((raw.max_total() - (0.3 * 7.0 + 0.7)).abs() < 1e-12);
        let total = raw.evaluate(&task, Some(&far), &mut b).unwrap();
        assert!((total - 2.1).abs() < 1e-6, "{total}");
    }

    #[test]
    fn imitation_inputs_must_match_the_reward() {
        let reward = loco();
        let mut b = reward.breakdown();
        let task = [TermInput::Residual { desired: &[1.0], current: &[0.5] }, TermInput::Indicator(true)];
        let err = reward.evaluate(&task, None, &mut b).unwrap_err();
        assert!(matches!(err, RewardError::Imitation { .. }), "{err}");
    }

    proptest! {
        #[test]
        fn total_lies_between_zero_and_the_sum_of_weights(
            x_vel in -10.0..10.0f64,
            upright in any::<bool>(),
            q in prop::collection::vec(-3.0..3.0f64, 2),
            contact in prop::collection::vec(any::<bool>(), 2),
        ) {
            let reward = loco();
            let mut b = reward.breakdown();
            let task = [TermInput::Residual { desired: &[1.0], current: &[x_vel] }, TermInput::Indicator(upright)];
            let total = reward.evaluate(&task, Some(&frame(&q, &contact)), &mut b).unwrap();
            prop_assert!(total >= 0.0 && total <= reward.max_total() * (1.0 + 1e-12), "{total}");
        }
    }
}
