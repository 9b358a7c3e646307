//! Algorithm 2 (REDUCESTATESPACE): which state variables the value function
//! needs.
//!
//! For each of `N` measured states `s` and each state variable `s_k`, the
//! variable is set `m` times to values drawn from `U(Delta_min, Delta_max)`
//! and the relative change of the mean perturbed value,
//! `|mean_m(V(s perturbed)) - V(s)| / |V(s)|`, is compared with
//! `delta_relevant`. A variable is *required* when the fraction of states at
//! which it was relevant reaches `delta_required`; implementing eq. 18,
//! `V(s+) ~ V(s*)` means the other variables can be left out.
//!
//! As printed, Algorithm 2 keeps `S_k` in both branches of its last `if` and
//! compares the signed `mu / V(s*)`; this module follows the text: required
//! when the mean reaches `delta_required`, and the absolute change.

use std::ops::Range;

use mes_env::ObsLayout;
use mes_nn::Rng;
use rand::RngExt;

use crate::{RelevanceReport, StateSelConfig, StateSelError, ValueFunction, VarRelevance};

/// What is perturbed together: a whole variable of the layout (a group such
/// as 12 joint velocities) or, with `per_column`, one of its columns.
#[derive(Clone, Debug)]
struct Unit {
    name: String,
    var: String,
    columns: Range<usize>,
}

fn units(layout: &ObsLayout, per_column: bool) -> Vec<Unit> {
    let mut out = Vec::new();
    for var in layout.vars() {
        let Some(cols) = layout.range(&var.name) else { continue };
        if per_column && var.width > 1 {
            for (j, c) in cols.enumerate() {
                out.push(Unit { name: format!("{}[{j}]", var.name), var: var.name.clone(), columns: c..c + 1 });
            }
        } else {
            out.push(Unit { name: var.name.clone(), var: var.name.clone(), columns: cols });
        }
    }
    out
}

/// `[Delta_min, Delta_max]` per column: the config's range for its variable,
/// else the range observed over the measured states (so a column that never
/// changes is never perturbed, and so never relevant).
fn column_ranges(
    config: &StateSelConfig,
    states: &[Vec<f32>],
    layout: &ObsLayout,
) -> Result<Vec<(f64, f64)>, StateSelError> {
    let mut ranges = vec![(f64::INFINITY, f64::NEG_INFINITY); layout.dim()];
    for s in states {
        for (r, &x) in ranges.iter_mut().zip(s) {
            *r = (r.0.min(f64::from(x)), r.1.max(f64::from(x)));
        }
    }
    for (name, &[lo, hi]) in &config.ranges {
        let cols = layout.range(name).ok_or_else(|| StateSelError::UnknownRangeVar {
            name: name.clone(),
            known: layout.names().map(str::to_owned).collect(),
        })?;
        ranges[cols].fill((lo, hi));
    }
    Ok(ranges)
}

fn check_states<'s>(
    config: &StateSelConfig,
    states: &'s [Vec<f32>],
    layout: &ObsLayout,
) -> Result<&'s [Vec<f32>], StateSelError> {
    let needed = config.measured_states;
    if states.len() < needed {
        return Err(StateSelError::TooFewStates { given: states.len(), needed });
    }
    let states = &states[..needed];
    for (index, s) in states.iter().enumerate() {
        if s.len() != layout.dim() {
            return Err(StateSelError::StateWidth { index, width: s.len(), expected: layout.dim() });
        }
        if let Some(column) = s.iter().position(|x| !x.is_finite()) {
            return Err(StateSelError::NonFiniteState { index, column });
        }
    }
    Ok(states)
}

fn finite(value: f64, index: usize) -> Result<f64, StateSelError> {
    if value.is_finite() { Ok(value) } else { Err(StateSelError::NonFiniteValue { index, value }) }
}

/// Algorithm 2 on the first `N` of `states` (rows laid out as `layout`).
///
/// The draws come from `rng` in a fixed order (state, variable, repetition,
/// column), so a seed fixes the report. Fails on a bad config, too few or
/// malformed states, a range for an unknown variable, or a non-finite value.
pub fn run_algorithm2(
    config: &StateSelConfig,
    v: &mut dyn ValueFunction,
    states: &[Vec<f32>],
    layout: &ObsLayout,
    rng: &mut Rng,
) -> Result<RelevanceReport, StateSelError> {
    config.validate()?;
    let states = check_states(config, states, layout)?;
    let ranges = column_ranges(config, states, layout)?;
    let units = units(layout, config.per_column);
    let m = config.perturbations;
    let mut relevance_sum = vec![0.0; units.len()];
    let mut relevant = vec![0usize; units.len()];
    let mut perturbed = vec![0.0f32; layout.dim()];
    for (index, s) in states.iter().enumerate() {
        let v0 = finite(v.value(s), index)?;
        let denom = v0.abs().max(config.value_epsilon);
        perturbed.copy_from_slice(s);
        for (k, unit) in units.iter().enumerate() {
            // Summing differences keeps the change of an ignored variable
            // exactly 0, which `mean(V) - V(s)` would not after rounding.
            let mut change = 0.0;
            for _ in 0..m {
                for c in unit.columns.clone() {
                    let (lo, hi) = ranges[c];
                    perturbed[c] = rng.random_range(lo..=hi) as f32;
                }
                change += finite(v.value(&perturbed), index)? - v0;
            }
            perturbed[unit.columns.clone()].copy_from_slice(&s[unit.columns.clone()]);
            let r = (change / m as f64).abs() / denom;
            relevance_sum[k] += r;
            relevant[k] += usize::from(r >= config.delta_relevant);
        }
    }
    let n = states.len() as f64;
    let vars = units
        .into_iter()
        .enumerate()
        .map(|(k, unit)| {
            let fraction_relevant = relevant[k] as f64 / n;
            VarRelevance {
                width: unit.columns.len(),
                name: unit.name,
                var: unit.var,
                mean_relevance: relevance_sum[k] / n,
                fraction_relevant,
                required: fraction_relevant >= config.delta_required,
            }
        })
        .collect();
    Ok(RelevanceReport {
        delta_relevant: config.delta_relevant,
        delta_required: config.delta_required,
        perturbations: m,
        measured_states: states.len(),
        per_column: config.per_column,
        vars,
    })
}

#[cfg(test)]
#[path = "relevance_tests.rs"]
mod tests;
