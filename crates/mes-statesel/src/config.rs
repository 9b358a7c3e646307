//! `StateSelConfig`: the thresholds and sample counts of Algorithms 1 and 2,
//! read from the `[statesel]` table of a config file.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::StateSelError;

/// Settings of the state selection (paper, section 4.2).
///
/// The paper gives only `delta_required = 0.1` (section 5.2); the other
/// defaults are choices of this crate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StateSelConfig {
    /// `m`: how many times each state variable is perturbed at a measured
    /// state; the perturbed values are averaged (Algorithm 2, lines 10-14).
    pub perturbations: usize,
    /// `N`: how many measured states the relevance is evaluated at
    /// (Algorithm 2, line 4); the first `N` states given are used.
    pub measured_states: usize,
    /// `delta_relevant`: a perturbation is *relevant* at a state when
    /// `|mean(V(s perturbed)) - V(s)| / |V(s)|` reaches it (line 15).
    pub delta_relevant: f64,
    /// `delta_required`: a variable is *required* when the fraction of
    /// states where it was relevant reaches it (line 23); 0.1 in the paper.
    pub delta_required: f64,
    /// The most trainings Algorithm 1 runs before it stops reducing.
    pub max_iterations: usize,
    /// Perturb and judge every column on its own instead of every named
    /// variable as a whole group (a variable is kept when any of its
    /// columns is required, since observations select whole variables).
    pub per_column: bool,
    /// The denominator is `max(|V(s)|, value_epsilon)`, so a value near 0
    /// does not turn a tiny change into a huge relative one. Set it to the
    /// scale of values that count as "about zero" for the task.
    pub value_epsilon: f64,
    /// `[Delta_min, Delta_max]` per variable name (applied to each of its
    /// columns); variables not listed use the range observed over the
    /// measured states.
    pub ranges: BTreeMap<String, [f64; 2]>,
}

impl Default for StateSelConfig {
    fn default() -> Self {
        Self {
            perturbations: 20,
            measured_states: 500,
            delta_relevant: 0.05,
            delta_required: 0.1,
            max_iterations: 5,
            per_column: false,
            value_epsilon: 1e-6,
            ranges: BTreeMap::new(),
        }
    }
}

fn bad(field: &'static str, value: impl ToString, reason: &'static str) -> StateSelError {
    StateSelError::Config { field, value: value.to_string(), reason }
}

impl StateSelConfig {
    /// Checks every field's range; the error names the first bad field and
    /// its value. Range names are checked against a layout later, by
    /// [`crate::run_algorithm2`].
    pub fn validate(&self) -> Result<(), StateSelError> {
        if self.perturbations < 1 {
            return Err(bad("statesel.perturbations", self.perturbations, "m must be at least 1"));
        }
        if self.measured_states < 1 {
            return Err(bad("statesel.measured_states", self.measured_states, "N must be at least 1"));
        }
        if !(self.delta_relevant > 0.0 && self.delta_relevant.is_finite()) {
            return Err(bad("statesel.delta_relevant", self.delta_relevant, "must be finite and > 0"));
        }
        if !(self.delta_required > 0.0 && self.delta_required <= 1.0) {
            return Err(bad("statesel.delta_required", self.delta_required, "must be in (0, 1]"));
        }
        if self.max_iterations < 1 {
            return Err(bad("statesel.max_iterations", self.max_iterations, "must be at least 1"));
        }
        if !(self.value_epsilon > 0.0 && self.value_epsilon.is_finite()) {
            return Err(bad("statesel.value_epsilon", self.value_epsilon, "must be finite and > 0"));
        }
        for (name, &[lo, hi]) in &self.ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(StateSelError::Config {
                    field: "statesel.ranges",
                    value: format!("{name} = [{lo}, {hi}]"),
                    reason: "needs finite bounds with min <= max",
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(config: &StateSelConfig) -> (&'static str, String) {
        match config.validate() {
            Err(StateSelError::Config { field, value, .. }) => (field, value),
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn defaults_are_valid_and_follow_the_paper() {
        let c = StateSelConfig::default();
        c.validate().unwrap();
        assert_eq!(c.delta_required, 0.1);
    }

    #[test]
    fn each_bad_field_is_named_with_its_value() {
        let d = StateSelConfig::default;
        let cases: [(StateSelConfig, &str, &str); 9] = [
            (StateSelConfig { perturbations: 0, ..d() }, "statesel.perturbations", "0"),
            (StateSelConfig { measured_states: 0, ..d() }, "statesel.measured_states", "0"),
            (StateSelConfig { delta_relevant: 0.0, ..d() }, "statesel.delta_relevant", "0"),
            (StateSelConfig { delta_relevant: f64::NAN, ..d() }, "statesel.delta_relevant", "NaN"),
            (StateSelConfig { delta_required: 0.0, ..d() }, "statesel.delta_required", "0"),
            (StateSelConfig { delta_required: 1.5, ..d() }, "statesel.delta_required", "1.5"),
            (StateSelConfig { max_iterations: 0, ..d() }, "statesel.max_iterations", "0"),
            (StateSelConfig { value_epsilon: -1.0, ..d() }, "statesel.value_epsilon", "-1"),
            (
                StateSelConfig { ranges: BTreeMap::from([("x".to_string(), [1.0, -1.0])]), ..d() },
                "statesel.ranges",
                "x = [1, -1]",
            ),
        ];
        for (config, field, value) in cases {
            assert_eq!(field_of(&config), (field, value.to_string()));
            let msg = config.validate().unwrap_err().to_string();
            assert!(msg.contains(field) && msg.contains(value), "{msg}");
        }
        StateSelConfig { delta_required: 1.0, ..d() }.validate().unwrap();
    }

    #[test]
    fn parses_from_toml_and_rejects_unknown_fields() {
        let c: StateSelConfig =
            toml::from_str("perturbations = 4\ndelta_required = 0.2\n[ranges]\nrandom_0 = [-1.0, 1.0]\n").unwrap();
        assert_eq!((c.perturbations, c.delta_required, c.measured_states), (4, 0.2, 500));
        assert_eq!(c.ranges["random_0"], [-1.0, 1.0]);
        let err = toml::from_str::<StateSelConfig>("m = 4\n").unwrap_err();
        assert!(err.to_string().contains("unknown field"), "{err}");
    }

    #[test]
    fn the_example_config_parses_and_validates() {
        #[derive(Deserialize)]
        struct File {
            statesel: StateSelConfig,
        }
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/statesel/pendulum-random10.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let file: File = toml::from_str(&text).unwrap();
        file.statesel.validate().unwrap();
        assert_eq!(file.statesel.delta_required, 0.1);
        assert_eq!(file.statesel.ranges.len(), 10);
    }
}
