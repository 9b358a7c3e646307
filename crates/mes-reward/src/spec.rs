//! Reward specifications as written in TOML (see `configs/rewards/`), and their
//! validation: every bad value is an error naming the file, the term and the value.

use std::collections::HashSet;
use std::path::Path;

use serde::Deserialize;

use crate::reward::log_names;
use crate::{
    DEFAULT_BOUNDARY_REWARD, ImitationReward, Kernel, Reward, RewardError, Term, WeightedReward, kappa_from_tolerance,
};

/// A whole reward: eq. 12 with a task part and an optional imitation part.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardSpec {
    pub name: String,
    pub description: Option<String>,
    /// `C`, the reward of an RBF term at its tolerance, in (0, 1); default 0.001
    /// (section 3.2.3).
    #[serde(default = "default_boundary_reward")]
    pub boundary_reward: f64,
    /// Eq. 12 as a split (default true): `r_task` and `r_imitation` are each
    /// divided by their own weight sum, so `w_task` and `w_imitation` are the
    /// parts' shares and a step earns at most `w_task + w_imitation`. False
    /// sums the raw weighted terms, where a 12-weight task part would drown a
    /// 1-weight imitation part whatever `w_imitation` says.
    #[serde(default = "default_normalise")]
    pub normalise: bool,
    pub task: TaskSpec,
    pub imitation: Option<ImitationSpec>,
}

/// The task reward of eq. 10 and its weight `w_task` in eq. 12.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// `w_task`, >= 0.
    pub weight: f64,
    pub terms: Vec<TermSpec>,
}

/// One term `w_i r_i` of eq. 10.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermSpec {
    /// Unique within the task; shown in logs as `task.<name>`.
    pub name: String,
    /// `w_i`, >= 0.
    pub weight: f64,
    pub kernel: KernelSpec,
    /// `delta_max` of an RBF term, > 0, in the unit of the quantity; absent for
    /// an indicator term.
    pub tolerance: Option<f64>,
    /// Another (ungated) term of this task whose `r_j` multiplies this one's
    /// `r_i`: the term pays only as far as the gate is met.
    pub gate: Option<String>,
    pub description: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelSpec {
    /// Eq. 11 on `x_d - x`.
    Rbf,
    /// Eq. 11 on `max(x_d - x, 0)` (section 5.3.2).
    OneSidedRbf,
    /// 1 when a condition holds, else 0.
    Indicator,
}

/// The imitation reward of eq. 13 and its weight `w_imitation` in eq. 12.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImitationSpec {
    /// `w_imitation`, >= 0.
    pub weight: f64,
    /// Joint positions; tolerance on `||q_ref - q||` in rad.
    pub q: SubRewardSpec,
    /// Joint velocities; tolerance on `||qdot_ref - qdot||` in rad/s.
    pub qdot: SubRewardSpec,
    /// Relative end-effector positions; tolerance on the norm in m.
    pub eef: SubRewardSpec,
    /// All feet's contacts match the reference; no tolerance.
    pub contact: SubRewardSpec,
}

/// A sub-reward of eq. 13: its weight and, for the RBF ones, its tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubRewardSpec {
    pub weight: f64,
    pub tolerance: Option<f64>,
}

fn default_boundary_reward() -> f64 {
    DEFAULT_BOUNDARY_REWARD
}

fn default_normalise() -> bool {
    true
}

/// The whole-reward fields are reported under this term name.
const REWARD_LEVEL: &str = "(reward)";

impl RewardSpec {
    /// Parses and validates; `file` names the text in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, RewardError> {
        let spec: Self =
            toml::from_str(text).map_err(|e| RewardError::Parse { file: file.to_path_buf(), source: Box::new(e) })?;
        spec.validate(file)?;
        Ok(spec)
    }

    /// Checks every range; the first bad value is returned as an error naming
    /// `file`, the term and the value.
    pub fn validate(&self, file: &Path) -> Result<(), RewardError> {
        let invalid = |term: &str, field: &'static str, value: String, reason: &'static str| RewardError::Invalid {
            file: file.to_path_buf(),
            term: term.to_owned(),
            field,
            value,
            reason,
        };
        if self.name.trim().is_empty() {
            return Err(invalid(REWARD_LEVEL, "name", format!("{:?}", self.name), "must not be empty"));
        }
        let c = self.boundary_reward;
        if !(c > 0.0 && c < 1.0) {
            return Err(invalid(REWARD_LEVEL, "boundary_reward", c.to_string(), "must lie in (0, 1)"));
        }
        check_weight(self.task.weight).map_err(|r| invalid("task", "weight", self.task.weight.to_string(), r))?;
        if self.task.terms.is_empty() {
            return Err(invalid("task", "terms", "[]".into(), "needs at least one term"));
        }
        let mut names = HashSet::new();
        for term in &self.task.terms {
            if term.name.trim().is_empty() {
                return Err(invalid("task", "name", format!("{:?}", term.name), "must not be empty"));
            }
            if !names.insert(term.name.as_str()) {
                return Err(invalid(&term.name, "name", format!("{:?}", term.name), "appears twice"));
            }
            check_weight(term.weight).map_err(|r| invalid(&term.name, "weight", term.weight.to_string(), r))?;
            check_tolerance(term.kernel != KernelSpec::Indicator, term.tolerance, c)
                .map_err(|(value, reason)| invalid(&term.name, "tolerance", value, reason))?;
        }
        for term in &self.task.terms {
            let Some(gate) = &term.gate else { continue };
            let shown = format!("{gate:?}");
            match self.task.terms.iter().find(|t| &t.name == gate) {
                None => return Err(invalid(&term.name, "gate", shown, "names no term of this task")),
                Some(t) if t.name == term.name => {
                    return Err(invalid(&term.name, "gate", shown, "a term cannot gate itself"));
                }
                Some(t) if t.gate.is_some() => {
                    return Err(invalid(&term.name, "gate", shown, "the gate is itself gated (no chains)"));
                }
                Some(_) => {}
            }
        }
        let task_sum: f64 = self.task.terms.iter().map(|t| t.weight).sum();
        if !task_sum.is_finite() {
            return Err(invalid("task", "terms", task_sum.to_string(), "the weights' sum overflows"));
        }
        if self.normalise && !(task_sum > 0.0) {
            return Err(invalid("task", "terms", task_sum.to_string(), "normalise needs a positive weight sum"));
        }
        if let Some(imitation) = &self.imitation {
            check_weight(imitation.weight)
                .map_err(|r| invalid("imitation", "weight", imitation.weight.to_string(), r))?;
            for (name, sub, has_tolerance) in imitation.parts() {
                check_weight(sub.weight).map_err(|r| invalid(name, "weight", sub.weight.to_string(), r))?;
                check_tolerance(has_tolerance, sub.tolerance, c)
                    .map_err(|(value, reason)| invalid(name, "tolerance", value, reason))?;
            }
            let sum: f64 = imitation.parts().iter().map(|(_, sub, _)| sub.weight).sum();
            if !sum.is_finite() {
                return Err(invalid("imitation", "weight", sum.to_string(), "the weights' sum overflows"));
            }
            if self.normalise && !(sum > 0.0) {
                return Err(invalid("imitation", "weight", sum.to_string(), "normalise needs a positive weight sum"));
            }
        }
        Ok(())
    }

    /// Builds a validated spec.
    pub(crate) fn build(&self) -> Reward {
        let c = self.boundary_reward;
        let kappa = |tolerance: Option<f64>| tolerance.map_or(0.0, |t| kappa_from_tolerance(t, c));
        let task = WeightedReward {
            terms: self
                .task
                .terms
                .iter()
                .map(|t| Term {
                    name: t.name.clone(),
                    weight: t.weight,
                    kernel: match t.kernel {
                        KernelSpec::Rbf => Kernel::Rbf { kappa: kappa(t.tolerance) },
                        KernelSpec::OneSidedRbf => Kernel::OneSidedRbf { kappa: kappa(t.tolerance) },
                        KernelSpec::Indicator => Kernel::Indicator,
                    },
                    gate: t.gate.as_ref().and_then(|g| self.task.terms.iter().position(|u| &u.name == g)),
                })
                .collect(),
        };
        let imitation = self.imitation.as_ref().map(|i| {
            let reward = ImitationReward {
                w_q: i.q.weight,
                kappa_q: kappa(i.q.tolerance),
                w_qdot: i.qdot.weight,
                kappa_qdot: kappa(i.qdot.tolerance),
                w_eef: i.eef.weight,
                kappa_eef: kappa(i.eef.tolerance),
                w_contact: i.contact.weight,
            };
            (i.weight, reward)
        });
        let log_names = log_names(&task, imitation.is_some());
        Reward {
            name: self.name.clone(),
            task_weight: self.task.weight,
            normalise: self.normalise,
            task,
            imitation,
            log_names,
        }
    }
}

impl ImitationSpec {
    /// `(name in errors and logs, spec, whether it is an RBF with a tolerance)`.
    fn parts(&self) -> [(&'static str, &SubRewardSpec, bool); 4] {
        [
            ("imitation.q", &self.q, true),
            ("imitation.qdot", &self.qdot, true),
            ("imitation.eef", &self.eef, true),
            ("imitation.contact", &self.contact, false),
        ]
    }
}

fn check_weight(weight: f64) -> Result<(), &'static str> {
    // Negative terms teach the agent to end episodes early (section 3.2.3).
    if weight.is_finite() && weight >= 0.0 { Ok(()) } else { Err("must be finite and non-negative") }
}

/// `boundary_reward` is the validated `c` of eq. 11.
fn check_tolerance(needed: bool, tolerance: Option<f64>, boundary_reward: f64) -> Result<(), (String, &'static str)> {
    match (needed, tolerance) {
        (true, Some(t)) if t.is_finite() && t > 0.0 => {
            // A tolerance of 1e-200 gave kappa = inf, and exp(-inf * 0) a NaN reward at the target.
            let kappa = kappa_from_tolerance(t, boundary_reward);
            if kappa.is_finite() && kappa > 0.0 {
                Ok(())
            } else {
                // Debug prints 1e-200 where Display writes out two hundred digits.
                Err((
                    format!("{t:?}"),
                    "is out of range: kappa = -ln(boundary_reward) / tolerance^2 must be finite and > 0",
                ))
            }
        }
        (true, Some(t)) => Err((t.to_string(), "must be finite and positive")),
        (true, None) => Err(("(missing)".into(), "an RBF term needs a tolerance")),
        (false, Some(t)) => Err((t.to_string(), "an indicator term has no tolerance")),
        (false, None) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn configs_dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards")
    }

    const GOOD: &str = r#"
        name = "stand"
        [task]
        weight = 1.0
        [[task.terms]]
        name = "z_pos"
        weight = 4.0
        kernel = "rbf"
        tolerance = 0.2
    "#;

    fn error_for(text: &str) -> String {
        Reward::from_toml_str(text, Path::new("configs/rewards/bad.toml")).unwrap_err().to_string()
    }

    #[test]
    fn every_shipped_reward_file_loads() {
        let mut loaded = Vec::new();
        for entry in std::fs::read_dir(configs_dir()).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let reward = Reward::load(&path).unwrap_or_else(|e| panic!("{e}"));
                assert!(reward.max_total() > 0.0, "{}", path.display());
                loaded.push(path.file_stem().unwrap().to_string_lossy().into_owned());
            }
        }
        loaded.sort();
        assert_eq!(
            loaded,
            ["cooperative", "gait_recovery", "grasp", "locomotion", "locomotion_straight", "pregrasp", "stand"]
        );
    }

    /// Weights by quantity: a `<quantity>.<label>` term adds to its quantity's.
    fn weights(reward: &Reward) -> Vec<(&str, f64)> {
        let mut out: Vec<(&str, f64)> = Vec::new();
        for t in reward.task().terms() {
            let q = t.name().split('.').next().unwrap();
            match out.iter_mut().find(|(n, _)| *n == q) {
                Some((_, w)) => *w += t.weight(),
                None => out.push((q, t.weight())),
            }
        }
        out
    }

    /// Table 2; `reg` (weight 1) is split evenly between joint velocity and
    /// torque; gait recovery's gravity weight (10) is split 7 gated + 3 not.
    #[test]
    fn shipped_rewards_carry_table_2_weights() {
        let load = |name: &str| Reward::load(configs_dir().join(name)).unwrap();
        let table = [
            ("gait_recovery.toml", 1.0, [1.0, 1.0, 1.0, 5.0, 10.0]),
            ("stand.toml", 1.0, [2.0, 2.0, 2.0, 4.0, 4.0]),
            ("locomotion.toml", 0.3, [6.0, 1.0, 0.0, 1.0, 3.0]),
        ];
        for (file, w_task, [x, y, z, z_pos, g]) in table {
            let reward = load(file);
            assert_eq!(reward.task_weight(), w_task, "{file}");
            assert_eq!(
                weights(&reward),
                [
                    ("x_vel", x),
                    ("y_vel", y),
                    ("z_vel", z),
                    ("z_pos", z_pos),
                    ("gravity", g),
                    ("reg_joint_velocity", 0.5),
                    ("reg_joint_torque", 0.5)
                ],
                "{file}"
            );
        }
        assert!(load("gait_recovery.toml").imitation().is_none());
        assert!(load("stand.toml").imitation().is_none());
        let (w_imit, imit) = load("locomotion.toml").imitation().map(|(w, r)| (w, r.clone())).unwrap();
        assert_eq!(w_imit, 0.7);
        assert_eq!((imit.w_q, imit.w_qdot, imit.w_contact, imit.w_eef), (0.5, 0.2, 0.05, 0.25));
    }

    /// Section 5.3.2: pregrasp w_contact 1 and w_object 3 on the one-sided
    /// pitch residual; grasp w_contact 1 and w_ef 1.
    #[test]
    fn shipped_dual_arm_rewards_carry_the_papers_weights() {
        let load = |name: &str| Reward::load(configs_dir().join(name)).unwrap();
        let pregrasp = load("pregrasp.toml");
        assert_eq!(weights(&pregrasp), [("ee_contact", 1.0), ("object_pitch", 3.0)]);
        assert_eq!(pregrasp.task().terms()[0].kernel(), Kernel::Indicator);
        assert!(matches!(pregrasp.task().terms()[1].kernel(), Kernel::OneSidedRbf { .. }));
        assert_eq!(weights(&load("grasp.toml")), [("finger_contact", 1.0), ("ef_position", 1.0)]);
        let cooperative = load("cooperative.toml");
        assert_eq!(&weights(&cooperative)[..2], [("ee_contact", 1.0), ("object_pitch", 3.0)]);
    }

    #[test]
    fn tolerance_sets_kappa_with_the_boundary_reward() {
        let reward = Reward::from_toml_str(GOOD, Path::new("good.toml")).unwrap();
        assert_eq!(reward.task().terms()[0].kernel(), Kernel::Rbf { kappa: kappa_from_tolerance(0.2, 1e-3) });
        let custom = GOOD.replace("[task]", "boundary_reward = 0.01\n[task]");
        let reward = Reward::from_toml_str(&custom, Path::new("good.toml")).unwrap();
        assert_eq!(reward.task().terms()[0].kernel(), Kernel::Rbf { kappa: kappa_from_tolerance(0.2, 0.01) });
    }

    #[test]
    fn negative_weight_is_an_error_naming_file_term_and_value() {
        let err = error_for(&GOOD.replace("weight = 4.0", "weight = -4.5"));
        for part in ["configs/rewards/bad.toml", "`z_pos`", "`weight`", "-4.5"] {
            assert!(err.contains(part), "{part:?} not in {err:?}");
        }
        let err = error_for(&GOOD.replace("weight = 1.0", "weight = -1.0"));
        assert!(err.contains("term `task`") && err.contains("-1"), "{err}");
        assert!(error_for(&GOOD.replace("weight = 4.0", "weight = nan")).contains("NaN"));
    }

    #[test]
    fn non_positive_tolerance_is_an_error_naming_file_term_and_value() {
        for (bad, shown) in [("0.0", "= 0:"), ("-0.25", "-0.25"), ("inf", "inf")] {
            let err = error_for(&GOOD.replace("tolerance = 0.2", &format!("tolerance = {bad}")));
            for part in ["configs/rewards/bad.toml", "`z_pos`", "`tolerance`", shown] {
                assert!(err.contains(part), "{part:?} not in {err:?}");
            }
        }
    }

    /// Found by `tests/fuzz.rs`: finite tolerances whose square under- or
    /// overflows, and weights whose sum overflows, were accepted (a NaN or
    /// zero reward at the target).
    #[test]
    fn tolerances_and_weights_out_of_float_range_are_errors() {
        for bad in ["3.9e-177", "1e-160", "1e200"] {
            let err = error_for(&GOOD.replace("tolerance = 0.2", &format!("tolerance = {bad}")));
            for part in ["configs/rewards/bad.toml", "`z_pos`", "`tolerance`", "kappa", &format!("= {bad}:")] {
                assert!(err.contains(part), "{part:?} not in {err:?}");
            }
        }
        let two = GOOD.replace("weight = 4.0", "weight = 1e308")
            + "[[task.terms]]\nname = \"y\"\nweight = 1e308\nkernel = \"indicator\"\n";
        let err = error_for(&two);
        assert!(err.contains("`terms`") && err.contains("overflows"), "{err}");
        let err = error_for(&two.replace("name = \"stand\"", "name = \"stand\"\nnormalise = false"));
        assert!(err.contains("overflows"), "{err}");
    }

    #[test]
    fn tolerances_must_fit_the_kernel() {
        assert!(error_for(&GOOD.replace("tolerance = 0.2", "")).contains("needs a tolerance"));
        let err = error_for(&GOOD.replace("kernel = \"rbf\"", "kernel = \"indicator\""));
        assert!(err.contains("no tolerance"), "{err}");
    }

    #[test]
    fn imitation_parts_are_validated_by_name() {
        let imitation = |contact: &str| {
            format!(
                "{GOOD}\n[imitation]\nweight = 0.7\nq = {{ weight = 0.5, tolerance = 1.0 }}\n\
                 qdot = {{ weight = 0.2, tolerance = 10.0 }}\neef = {{ weight = 0.25, tolerance = 0.2 }}\n\
                 contact = {contact}\n"
            )
        };
        assert!(Reward::from_toml_str(&imitation("{ weight = 0.05 }"), Path::new("x.toml")).is_ok());
        let err = error_for(&imitation("{ weight = -0.05 }"));
        assert!(err.contains("`imitation.contact`") && err.contains("-0.05"), "{err}");
        let err = error_for(&imitation("{ weight = 0.05, tolerance = 1.0 }"));
        assert!(err.contains("`imitation.contact`") && err.contains("no tolerance"), "{err}");
        let err = error_for(&imitation("{ weight = 0.05 }").replace("tolerance = 10.0", "tolerance = -3.0"));
        assert!(err.contains("`imitation.qdot`") && err.contains("-3"), "{err}");
    }

    #[test]
    fn unknown_fields_and_duplicates_are_rejected() {
        let err = error_for(&GOOD.replace("kernel = \"rbf\"", "kernel = \"rbf\"\ntolerence = 0.1"));
        assert!(err.contains("bad.toml") && err.contains("tolerence"), "{err}");
        let err = error_for(&GOOD.replace("[task]", "kapa = 3\n[task]"));
        assert!(err.contains("kapa"), "{err}");
        let twice = format!("{GOOD}\n[[task.terms]]\nname = \"z_pos\"\nweight = 1.0\nkernel = \"indicator\"\n");
        assert!(error_for(&twice).contains("appears twice"));
        assert!(error_for(&GOOD.replace("[task]", "boundary_reward = 1.0\n[task]")).contains("(0, 1)"));
        let empty = "name = \"e\"\n[task]\nweight = 1.0\nterms = []\n";
        assert!(error_for(empty).contains("at least one term"));
    }

    #[test]
    fn gates_must_name_an_ungated_other_term() {
        let two =
            format!("{GOOD}\n[[task.terms]]\nname = \"gravity\"\nweight = 2.0\nkernel = \"rbf\"\ntolerance = 1.0\n");
        let gated = |gate: &str| format!("{two}gate = \"{gate}\"\n");
        let reward = Reward::from_toml_str(&gated("z_pos"), Path::new("x.toml")).unwrap();
        assert_eq!(reward.task().terms()[1].gate(), Some(0));
        assert_eq!(reward.task().terms()[0].gate(), None);
        let err = error_for(&gated("z_poz"));
        assert!(err.contains("`gravity`") && err.contains("`gate`") && err.contains("z_poz"), "{err}");
        assert!(error_for(&gated("gravity")).contains("itself"));
        let chain = gated("z_pos").replace("tolerance = 0.2", "tolerance = 0.2\ngate = \"gravity\"");
        assert!(error_for(&chain).contains("no chains"), "{}", error_for(&chain));
    }

    #[test]
    fn a_missing_file_is_an_error_naming_it() {
        let err = Reward::load("configs/rewards/does_not_exist.toml").unwrap_err().to_string();
        assert!(err.contains("does_not_exist.toml"), "{err}");
    }
}
