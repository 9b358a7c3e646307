//! `RelevanceReport`: the outcome of Algorithm 2 and the files made from it.

use std::path::Path;

use mes_env::ObsSelection;
use serde::{Deserialize, Serialize};

use crate::StateSelError;

/// The relevance of one perturbed unit: a state variable, or one column of
/// it when the config's `per_column` is set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VarRelevance {
    /// The variable's name, or `var[j]` for column `j` of a wider variable.
    pub name: String,
    /// The layout variable it belongs to (equal to `name` per variable).
    pub var: String,
    /// Columns perturbed together.
    pub width: usize,
    /// The relative value change `|mean(V(s perturbed)) - V(s)| / |V(s)|`,
    /// averaged over the measured states.
    pub mean_relevance: f64,
    /// The fraction of measured states where that change reached
    /// `delta_relevant` (`MEAN(requiredStates[k])` in Algorithm 2).
    pub fraction_relevant: f64,
    /// `fraction_relevant >= delta_required`.
    pub required: bool,
}

/// Algorithm 2's verdict on every state variable, in layout order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RelevanceReport {
    pub delta_relevant: f64,
    pub delta_required: f64,
    /// `m`.
    pub perturbations: usize,
    /// `N`.
    pub measured_states: usize,
    pub per_column: bool,
    pub vars: Vec<VarRelevance>,
}

fn write(path: &Path, text: &str) -> Result<(), StateSelError> {
    std::fs::write(path, text).map_err(|source| StateSelError::Io { path: path.to_path_buf(), source })
}

impl RelevanceReport {
    /// `S+`: the layout variables to keep, in layout order. Per column, a
    /// variable is kept when any of its columns is required, because an
    /// observation selects whole variables.
    pub fn required_vars(&self) -> Vec<String> {
        self.layout_vars(true)
    }

    /// `S-`: the layout variables none of whose columns is required.
    pub fn removed_vars(&self) -> Vec<String> {
        self.layout_vars(false)
    }

    fn layout_vars(&self, required: bool) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for r in &self.vars {
            if out.last() == Some(&r.var) {
                continue;
            }
            let kept = self.vars.iter().any(|o| o.var == r.var && o.required);
            if kept == required {
                out.push(r.var.clone());
            }
        }
        out
    }

    /// The required variables as mes-env's selection.
    pub fn selection(&self) -> ObsSelection {
        ObsSelection { vars: self.required_vars() }
    }

    /// A run-config snippet emitting only the required variables:
    /// `[env]` then `select = ["a", "b"]`. Empty when nothing is required,
    /// which an env rejects.
    pub fn selection_toml(&self) -> String {
        let names: Vec<String> = self.required_vars().into_iter().map(|n| toml::Value::String(n).to_string()).collect();
        format!("[env]\nselect = [{}]\n", names.join(", "))
    }

    /// The report as pretty-printed JSON.
    pub fn to_json(&self) -> Result<String, StateSelError> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// Writes [`RelevanceReport::to_json`] to `path`.
    pub fn write_json(&self, path: &Path) -> Result<(), StateSelError> {
        write(path, &self.to_json()?)
    }

    /// Writes the bar plot of the relevance per variable (Figure 6) to `path`.
    pub fn write_svg(&self, path: &Path) -> Result<(), StateSelError> {
        crate::plot::draw_bars(self, path)
    }

    /// Creates `dir` and writes `relevance.json`, `relevance.svg` and
    /// `selection.toml` into it.
    pub fn write_all(&self, dir: &Path) -> Result<(), StateSelError> {
        std::fs::create_dir_all(dir).map_err(|source| StateSelError::Io { path: dir.to_path_buf(), source })?;
        self.write_json(&dir.join("relevance.json"))?;
        self.write_svg(&dir.join("relevance.svg"))?;
        write(&dir.join("selection.toml"), &self.selection_toml())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(name: &str, var: &str, required: bool) -> VarRelevance {
        let f = if required { 0.5 } else { 0.0 };
        VarRelevance { name: name.into(), var: var.into(), width: 1, mean_relevance: f, fraction_relevant: f, required }
    }

    fn report(vars: Vec<VarRelevance>) -> RelevanceReport {
        RelevanceReport {
            delta_relevant: 0.05,
            delta_required: 0.1,
            perturbations: 4,
            measured_states: 10,
            per_column: true,
            vars,
        }
    }

    #[test]
    fn columns_keep_their_whole_variable() {
        let r = report(vec![
            entry("cos_theta", "cos_theta", true),
            entry("q[0]", "q", false),
            entry("q[1]", "q", true),
            entry("dq[0]", "dq", false),
            entry("dq[1]", "dq", false),
            entry("random_0", "random_0", false),
        ]);
        assert_eq!(r.required_vars(), ["cos_theta", "q"]);
        assert_eq!(r.removed_vars(), ["dq", "random_0"]);
        assert_eq!(r.selection().vars, ["cos_theta", "q"]);
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Snippet {
        env: EnvSelect,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct EnvSelect {
        select: Vec<String>,
    }

    #[test]
    fn selection_toml_parses_back_to_the_required_list() {
        let r = report(vec![
            entry("theta_dot", "theta_dot", true),
            entry("odd \"name\"", "odd \"name\"", true),
            entry("random_3", "random_3", false),
        ]);
        let text = r.selection_toml();
        assert!(text.starts_with("[env]\nselect = ["), "{text}");
        let back: Snippet = toml::from_str(&text).unwrap();
        assert_eq!(back.env.select, r.required_vars());
        assert_eq!(back.env.select, ["theta_dot", "odd \"name\""]);
    }

    #[test]
    fn json_round_trips_and_files_are_written() {
        let r = report(vec![entry("a", "a", true), entry("b", "b", false)]);
        let back: RelevanceReport = serde_json::from_str(&r.to_json().unwrap()).unwrap();
        assert_eq!(back, r);
        let dir = std::env::temp_dir().join(format!("mes-statesel-report-{}", std::process::id()));
        r.write_all(&dir).unwrap();
        let svg = std::fs::read_to_string(dir.join("relevance.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("\na\n</text>") && svg.contains("<rect"), "{svg}");
        assert_eq!(std::fs::read_to_string(dir.join("selection.toml")).unwrap(), r.selection_toml());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
