//! Algorithm 2 on analytic value functions whose answer is known.

use std::collections::BTreeMap;

use mes_env::ObsLayout;
use mes_nn::seeded_rng;
use rand::RngExt;

use super::*;

fn states(n: usize, dim: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = seeded_rng(seed);
    (0..n).map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect()).collect()
}

fn config() -> StateSelConfig {
    StateSelConfig { perturbations: 10, measured_states: 200, ..StateSelConfig::default() }
}

fn run(
    config: &StateSelConfig,
    v: &mut dyn ValueFunction,
    layout: &ObsLayout,
    seed: u64,
) -> Result<RelevanceReport, StateSelError> {
    run_algorithm2(config, v, &states(config.measured_states, layout.dim(), 7), layout, &mut seeded_rng(seed))
}

fn analytic(s: &[f32]) -> f64 {
    let (s0, s2) = (f64::from(s[0]), f64::from(s[2]));
    10.0 + 3.0 * s0 + s2 * s2
}

#[test]
fn only_the_variables_v_depends_on_are_required() {
    let layout = ObsLayout::numbered("s", 5).unwrap();
    // s2^2 moves V = 10 + ... by at most 1, hence a 1 % threshold.
    let config = StateSelConfig { delta_relevant: 0.01, ..config() };
    let report = run(&config, &mut analytic, &layout, 1).unwrap();
    let required: Vec<bool> = report.vars.iter().map(|v| v.required).collect();
    assert_eq!(required, [true, false, true, false, false]);
    assert_eq!(report.required_vars(), ["s_0", "s_2"]);
    assert_eq!(report.removed_vars(), ["s_1", "s_3", "s_4"]);
    for k in [1, 3, 4] {
        assert_eq!(report.vars[k].mean_relevance, 0.0, "{}", report.vars[k].name);
        assert_eq!(report.vars[k].fraction_relevant, 0.0, "{}", report.vars[k].name);
    }
    // 3 s0 moves V further than s2^2 does.
    assert!(report.vars[0].mean_relevance > report.vars[2].mean_relevance);
    assert!(report.vars[0].fraction_relevant > 0.5, "{:?}", report.vars[0]);
    assert_eq!((report.measured_states, report.perturbations), (200, 10));
}

#[test]
fn a_group_is_required_when_one_of_its_columns_matters() {
    let layout = ObsLayout::from_pairs(&[("a", 1), ("joint_vel", 3), ("b", 1)]).unwrap();
    // Only column 2 of `joint_vel` (observation column 3) enters V.
    let mut v = |s: &[f32]| 5.0 + 2.0 * f64::from(s[3]);
    let grouped = run(&config(), &mut v, &layout, 2).unwrap();
    assert_eq!(
        grouped.vars.iter().map(|r| (r.name.as_str(), r.width)).collect::<Vec<_>>(),
        [("a", 1), ("joint_vel", 3), ("b", 1)]
    );
    assert_eq!(grouped.required_vars(), ["joint_vel"]);

    let per_column = StateSelConfig { per_column: true, ..config() };
    let columns = run(&per_column, &mut v, &layout, 2).unwrap();
    let names: Vec<&str> = columns.vars.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(names, ["a", "joint_vel[0]", "joint_vel[1]", "joint_vel[2]", "b"]);
    let required: Vec<bool> = columns.vars.iter().map(|r| r.required).collect();
    assert_eq!(required, [false, false, false, true, false]);
    assert_eq!(columns.required_vars(), ["joint_vel"]);
}

#[test]
fn a_constant_value_requires_nothing() {
    let layout = ObsLayout::numbered("s", 4).unwrap();
    let report = run(&config(), &mut |_: &[f32]| -42.0, &layout, 3).unwrap();
    assert!(report.vars.iter().all(|v| !v.required && v.mean_relevance == 0.0));
    assert!(report.required_vars().is_empty());
}

#[test]
fn the_same_seed_gives_the_same_report() {
    let layout = ObsLayout::numbered("s", 5).unwrap();
    let a = run(&config(), &mut analytic, &layout, 11).unwrap();
    let b = run(&config(), &mut analytic, &layout, 11).unwrap();
    let c = run(&config(), &mut analytic, &layout, 12).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.vars[0].mean_relevance, c.vars[0].mean_relevance);
}

#[test]
fn thresholds_decide_relevant_and_required() {
    // V = 1 + s0 / 100 on states in [-1, 1): relative changes of at most 2 %.
    let layout = ObsLayout::numbered("s", 2).unwrap();
    let mut v = |s: &[f32]| 1.0 + f64::from(s[0]) * 0.01;
    let strict = StateSelConfig { delta_relevant: 0.5, ..config() };
    assert!(run(&strict, &mut v, &layout, 4).unwrap().required_vars().is_empty());
    let loose = StateSelConfig { delta_relevant: 1e-4, ..config() };
    let report = run(&loose, &mut v, &layout, 4).unwrap();
    assert_eq!(report.required_vars(), ["s_0"]);
    assert!(report.vars[0].fraction_relevant > 0.9);
}

#[test]
fn configured_ranges_replace_the_observed_ones() {
    let layout = ObsLayout::numbered("s", 2).unwrap();
    let mut v = |s: &[f32]| 10.0 + f64::from(s[1]);
    // A zero-width range never moves s_1, so it is never relevant.
    let pinned = StateSelConfig { ranges: BTreeMap::from([("s_1".to_string(), [0.25, 0.25])]), ..config() };
    let mut constant = vec![vec![0.25f32, 0.25]; 200];
    constant.iter_mut().enumerate().for_each(|(i, s)| s[0] = i as f32 / 200.0);
    let report = run_algorithm2(&pinned, &mut v, &constant, &layout, &mut seeded_rng(0)).unwrap();
    assert_eq!(report.vars[1].mean_relevance, 0.0);
    // A wide range makes it relevant although the states never vary it.
    let wide = StateSelConfig { ranges: BTreeMap::from([("s_1".to_string(), [-5.0, 5.0])]), ..config() };
    let report = run_algorithm2(&wide, &mut v, &constant, &layout, &mut seeded_rng(0)).unwrap();
    assert_eq!(report.required_vars(), ["s_1"]);
}

#[test]
fn epsilon_guards_a_zero_value() {
    let layout = ObsLayout::numbered("s", 1).unwrap();
    let zero = vec![vec![0.0f32]; 10];
    let ranges = BTreeMap::from([("s_0".to_string(), [-1.0, 1.0])]);
    let mut v = |s: &[f32]| 1e-3 * f64::from(s[0]);
    let config = StateSelConfig { measured_states: 10, value_epsilon: 1.0, ranges, ..config() };
    let report = run_algorithm2(&config, &mut v, &zero, &layout, &mut seeded_rng(0)).unwrap();
    assert!(report.vars[0].mean_relevance.is_finite() && report.vars[0].mean_relevance <= 1e-3);
    assert!(report.required_vars().is_empty());
}

#[test]
fn bad_input_is_an_error() {
    let layout = ObsLayout::numbered("s", 2).unwrap();
    let mut v = |_: &[f32]| 1.0;
    let c = StateSelConfig { measured_states: 3, ..config() };
    let rng = &mut seeded_rng(0);
    let few = run_algorithm2(&c, &mut v, &vec![vec![0.0; 2]; 2], &layout, rng).unwrap_err();
    assert!(matches!(few, StateSelError::TooFewStates { given: 2, needed: 3 }), "{few}");
    let mut rows = vec![vec![0.0f32; 2]; 3];
    rows[1] = vec![0.0; 3];
    let wide = run_algorithm2(&c, &mut v, &rows, &layout, rng).unwrap_err();
    assert!(matches!(wide, StateSelError::StateWidth { index: 1, width: 3, expected: 2 }), "{wide}");
    rows[1] = vec![0.0, f32::NAN];
    let nan = run_algorithm2(&c, &mut v, &rows, &layout, rng).unwrap_err();
    assert!(matches!(nan, StateSelError::NonFiniteState { index: 1, column: 1 }), "{nan}");
    let rows = vec![vec![0.0f32; 2]; 3];
    let bad_v = run_algorithm2(&c, &mut |_: &[f32]| f64::NAN, &rows, &layout, rng).unwrap_err();
    assert!(matches!(bad_v, StateSelError::NonFiniteValue { index: 0, .. }), "{bad_v}");
    let unknown = StateSelConfig { ranges: BTreeMap::from([("theta".to_string(), [0.0, 1.0])]), ..c.clone() };
    let err = run_algorithm2(&unknown, &mut v, &rows, &layout, rng).unwrap_err();
    assert!(err.to_string().contains("`theta`") && err.to_string().contains("s_0, s_1"), "{err}");
    let zero_m = StateSelConfig { perturbations: 0, ..c };
    let err = run_algorithm2(&zero_m, &mut v, &rows, &layout, rng).unwrap_err();
    assert!(matches!(err, StateSelError::Config { field: "statesel.perturbations", .. }), "{err}");
}
