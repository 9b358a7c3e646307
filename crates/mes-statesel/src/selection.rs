//! Algorithm 1 (SELECTSTATESPACE): train, reduce with Algorithm 2, retrain
//! on the reduced state space until it stops shrinking.
//!
//! Training is the caller's: it implements [`StateSpaceTrainer`], so this
//! crate needs neither a simulator nor the command line.

use std::path::Path;

use mes_env::ObsLayout;
use mes_nn::Rng;

use crate::{RelevanceReport, StateSelConfig, StateSelError, ValueFunction, run_algorithm2};

/// What one training (Algorithm 1, line 4) hands to Algorithm 2.
pub struct Trained {
    /// The learned `V(s)` on observations of `layout`.
    pub value: Box<dyn ValueFunction>,
    /// States measured while rolling out the trained policy, as `layout` rows
    /// (at least the config's `measured_states`).
    pub states: Vec<Vec<f32>>,
    /// The observation layout trained on; its names must be the `vars` asked for.
    pub layout: ObsLayout,
}

impl std::fmt::Debug for Trained {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trained").field("states", &self.states.len()).field("layout", &self.layout).finish()
    }
}

/// Trains `pi(a|s)` and `V(s)` with `s` restricted to the named variables.
pub trait StateSpaceTrainer {
    /// Training number `iteration` (from 0) on the variables `vars`, in order.
    fn train(&mut self, vars: &[String], iteration: usize)
    -> Result<Trained, Box<dyn std::error::Error + Send + Sync>>;
}

/// The result of Algorithm 1.
#[derive(Clone, Debug, PartialEq)]
pub struct SelectionOutcome {
    /// `S+`: the selected variables (the last reduction's when not converged).
    pub vars: Vec<String>,
    /// Trainings run.
    pub iterations: usize,
    /// Whether the last reduction removed nothing (line 6), rather than
    /// `max_iterations` ending the loop.
    pub converged: bool,
    /// Algorithm 2's report of every iteration.
    pub reports: Vec<RelevanceReport>,
}

impl SelectionOutcome {
    /// Writes each report with [`RelevanceReport::write_all`] to
    /// `dir/iteration-<i>/`, and the final selection to `dir/selection.toml`.
    pub fn write_all(&self, dir: &Path) -> Result<(), StateSelError> {
        for (i, report) in self.reports.iter().enumerate() {
            report.write_all(&dir.join(format!("iteration-{i}")))?;
        }
        let text = self.reports.last().map(RelevanceReport::selection_toml).unwrap_or_default();
        let path = dir.join("selection.toml");
        std::fs::write(&path, text).map_err(|source| StateSelError::Io { path, source })
    }
}

/// Algorithm 1 from the initial state space `initial` (`S^0`).
///
/// Fails on a bad config, a trainer error, a trained layout that is not
/// `vars`, an Algorithm 2 error, or a reduction that keeps no variable.
pub fn select_state_space(
    config: &StateSelConfig,
    trainer: &mut dyn StateSpaceTrainer,
    initial: &[String],
    rng: &mut Rng,
) -> Result<SelectionOutcome, StateSelError> {
    config.validate()?;
    if let Some(name) = config.ranges.keys().find(|n| !initial.contains(n)) {
        return Err(StateSelError::UnknownRangeVar { name: name.clone(), known: initial.to_vec() });
    }
    let mut vars = initial.to_vec();
    let mut reports = Vec::new();
    for iteration in 0..config.max_iterations {
        // Ranges of variables removed by an earlier iteration no longer apply.
        let mut config = config.clone();
        config.ranges.retain(|name, _| vars.contains(name));
        let mut trained =
            trainer.train(&vars, iteration).map_err(|source| StateSelError::Trainer { iteration, source })?;
        let found: Vec<String> = trained.layout.names().map(str::to_owned).collect();
        if found != vars {
            return Err(StateSelError::LayoutMismatch { iteration, expected: vars, found });
        }
        let report = run_algorithm2(&config, trained.value.as_mut(), &trained.states, &trained.layout, rng)?;
        let next = report.required_vars();
        reports.push(report);
        if next.is_empty() {
            return Err(StateSelError::NothingRequired { iteration });
        }
        if next == vars {
            return Ok(SelectionOutcome { vars, iterations: iteration + 1, converged: true, reports });
        }
        vars = next;
    }
    Ok(SelectionOutcome { vars, iterations: config.max_iterations, converged: false, reports })
}

#[cfg(test)]
mod tests {
    use mes_nn::seeded_rng;
    use rand::RngExt;

    use super::*;

    /// Iteration `i` learns a V that depends on the first `depends[i]`
    /// variables still trained on, like a value function that approximates
    /// better once irrelevant inputs are gone.
    struct Shrinking {
        depends: Vec<usize>,
        calls: Vec<Vec<String>>,
    }

    impl StateSpaceTrainer for Shrinking {
        fn train(
            &mut self,
            vars: &[String],
            iteration: usize,
        ) -> Result<Trained, Box<dyn std::error::Error + Send + Sync>> {
            self.calls.push(vars.to_vec());
            let k = self.depends[iteration.min(self.depends.len() - 1)].min(vars.len());
            let layout = ObsLayout::new(vars.iter().map(|v| mes_env::StateVar::new(v.clone(), 1)))?;
            let mut rng = seeded_rng(iteration as u64);
            let states = (0..50).map(|_| (0..vars.len()).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
            let value = move |s: &[f32]| 10.0 + s[..k].iter().map(|&x| 2.0 * f64::from(x)).sum::<f64>();
            Ok(Trained { value: Box::new(value), states, layout })
        }
    }

    fn config(max_iterations: usize) -> StateSelConfig {
        StateSelConfig { perturbations: 8, measured_states: 50, max_iterations, ..StateSelConfig::default() }
    }

    fn names(k: usize) -> Vec<String> {
        (0..k).map(|i| format!("x{i}")).collect()
    }

    #[test]
    fn reduces_until_nothing_more_is_removed() {
        let mut trainer = Shrinking { depends: vec![4, 2], calls: Vec::new() };
        let out = select_state_space(&config(10), &mut trainer, &names(6), &mut seeded_rng(0)).unwrap();
        assert_eq!(out.vars, ["x0", "x1"]);
        assert_eq!((out.iterations, out.converged, out.reports.len()), (3, true, 3));
        assert_eq!(trainer.calls, [names(6), names(4), names(2)]);
        assert_eq!(out.reports[0].removed_vars(), ["x4", "x5"]);
    }

    #[test]
    fn max_iterations_caps_the_loop() {
        let mut trainer = Shrinking { depends: vec![4, 2], calls: Vec::new() };
        let out = select_state_space(&config(2), &mut trainer, &names(6), &mut seeded_rng(0)).unwrap();
        assert_eq!(out.vars, ["x0", "x1"]);
        assert_eq!((out.iterations, out.converged), (2, false));
        assert_eq!(trainer.calls.len(), 2);
    }

    #[test]
    fn a_value_that_ignores_everything_is_an_error() {
        let mut trainer = Shrinking { depends: vec![0], calls: Vec::new() };
        let err = select_state_space(&config(3), &mut trainer, &names(3), &mut seeded_rng(0)).unwrap_err();
        assert!(matches!(err, StateSelError::NothingRequired { iteration: 0 }), "{err}");
    }

    struct WrongLayout;

    impl StateSpaceTrainer for WrongLayout {
        fn train(&mut self, _: &[String], _: usize) -> Result<Trained, Box<dyn std::error::Error + Send + Sync>> {
            let layout = ObsLayout::numbered("y", 2)?;
            Ok(Trained { value: Box::new(|_: &[f32]| 1.0), states: vec![vec![0.0; 2]; 50], layout })
        }
    }

    struct Failing;

    impl StateSpaceTrainer for Failing {
        fn train(&mut self, _: &[String], _: usize) -> Result<Trained, Box<dyn std::error::Error + Send + Sync>> {
            Err("simulator crashed".into())
        }
    }

    #[test]
    fn trainer_errors_and_mismatched_layouts_are_reported() {
        let err = select_state_space(&config(3), &mut WrongLayout, &names(2), &mut seeded_rng(0)).unwrap_err();
        assert!(matches!(&err, StateSelError::LayoutMismatch { iteration: 0, .. }), "{err}");
        let err = select_state_space(&config(3), &mut Failing, &names(2), &mut seeded_rng(0)).unwrap_err();
        assert_eq!(err.to_string(), "iteration 0: training failed: simulator crashed");
    }
}
