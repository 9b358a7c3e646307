//! Named observation layouts: which columns of the observation vector hold
//! which state variable.
//!
//! State selection (section 4.2) and per-expert state spaces (section 4.1)
//! refer to state variables by name; this module turns names into columns.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::EnvError;

/// One named state variable occupying `width` consecutive columns.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateVar {
    /// Unique within a layout, e.g. `joint_vel`.
    pub name: String,
    /// Number of columns, e.g. 12 for the joint velocities of a quadruped.
    pub width: usize,
}

impl StateVar {
    /// A variable `name` of `width` columns (validated when added to a layout).
    pub fn new(name: impl Into<String>, width: usize) -> Self {
        Self { name: name.into(), width }
    }
}

/// An ordered list of state variables, laid out back to back.
///
/// Invariants: names are non-empty and unique, widths are at least 1.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ObsLayout {
    vars: Vec<StateVar>,
    /// `starts[i]` is the first column of `vars[i]`.
    starts: Vec<usize>,
    dim: usize,
}

impl ObsLayout {
    /// Fails on an empty name, a zero width or a repeated name.
    pub fn new(vars: impl IntoIterator<Item = StateVar>) -> Result<Self, EnvError> {
        let mut layout = Self::default();
        for var in vars {
            layout.push(var)?;
        }
        Ok(layout)
    }

    /// Shorthand for `new` from `(name, width)` pairs.
    pub fn from_pairs(pairs: &[(&str, usize)]) -> Result<Self, EnvError> {
        Self::new(pairs.iter().map(|&(name, width)| StateVar::new(name, width)))
    }

    /// `prefix_0 .. prefix_{k-1}`, each of width 1.
    pub fn numbered(prefix: &str, k: usize) -> Result<Self, EnvError> {
        Self::new((0..k).map(|i| StateVar::new(format!("{prefix}_{i}"), 1)))
    }

    /// Appends `var` after the last column.
    pub fn push(&mut self, var: StateVar) -> Result<(), EnvError> {
        if var.name.is_empty() {
            return Err(EnvError::Layout(format!("state variable {} has an empty name", self.vars.len())));
        }
        if var.width == 0 {
            return Err(EnvError::Layout(format!("state variable `{}` has width 0", var.name)));
        }
        if self.index_of(&var.name).is_some() {
            return Err(EnvError::DuplicateVar { name: var.name });
        }
        self.starts.push(self.dim);
        self.dim += var.width;
        self.vars.push(var);
        Ok(())
    }

    /// `self`'s variables followed by `other`'s; fails on a shared name.
    pub fn concat(&self, other: &ObsLayout) -> Result<ObsLayout, EnvError> {
        let mut out = self.clone();
        for var in &other.vars {
            out.push(var.clone())?;
        }
        Ok(out)
    }

    /// Total number of columns.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of variables (not columns).
    pub fn len(&self) -> usize {
        self.vars.len()
    }

    /// Whether the layout has no variable.
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }

    /// The variables in column order.
    pub fn vars(&self) -> &[StateVar] {
        &self.vars
    }

    /// One name per column: `name` for a one-column variable, `name[i]`
    /// for each column of a wider one.
    pub fn column_names(&self) -> Vec<String> {
        self.vars
            .iter()
            .flat_map(|v| {
                (0..v.width).map(move |i| if v.width == 1 { v.name.clone() } else { format!("{}[{i}]", v.name) })
            })
            .collect()
    }

    /// The variable names in column order.
    pub fn names(&self) -> impl ExactSizeIterator<Item = &str> + '_ {
        self.vars.iter().map(|v| v.name.as_str())
    }

    /// The columns of variable `name`, if the layout has it.
    pub fn range(&self, name: &str) -> Option<Range<usize>> {
        self.index_of(name).map(|i| self.starts[i]..self.starts[i] + self.vars[i].width)
    }

    /// The columns of the named variables, concatenated in the order given
    /// (for per-expert input index lists).
    ///
    /// Fails on an unknown name (the error lists the known ones), a repeated
    /// name or an empty list.
    pub fn columns<S: AsRef<str>>(&self, names: &[S]) -> Result<Vec<usize>, EnvError> {
        Ok(self.select(names)?.1)
    }

    /// The sub-layout of the named variables, in the order given, and the
    /// columns of `self` it is made of (`columns[j]` feeds output column `j`).
    ///
    /// Fails like [`ObsLayout::columns`].
    pub fn select<S: AsRef<str>>(&self, names: &[S]) -> Result<(ObsLayout, Vec<usize>), EnvError> {
        if names.is_empty() {
            return Err(EnvError::EmptySelection);
        }
        let mut layout = ObsLayout::default();
        let mut columns = Vec::new();
        for name in names {
            let name = name.as_ref();
            let i = self.index_of(name).ok_or_else(|| self.unknown(name))?;
            // `push` rejects a name selected twice.
            layout.push(self.vars[i].clone())?;
            columns.extend(self.starts[i]..self.starts[i] + self.vars[i].width);
        }
        Ok((layout, columns))
    }

    fn index_of(&self, name: &str) -> Option<usize> {
        // Catalogues hold tens of variables: a scan beats hashing here.
        self.vars.iter().position(|v| v.name == name)
    }

    fn unknown(&self, name: &str) -> EnvError {
        EnvError::UnknownVar { name: name.to_owned(), known: self.names().map(str::to_owned).collect() }
    }
}

/// An env that publishes the names of its observation columns.
///
/// Invariant: `layout().dim() == observation_space().dim()`.
pub trait Catalogue {
    /// The names of the observation's columns.
    fn layout(&self) -> &ObsLayout;
}

impl<E: Catalogue + ?Sized> Catalogue for Box<E> {
    fn layout(&self) -> &ObsLayout {
        (**self).layout()
    }
}

/// Which state variables an env should emit, as read from a config file:
/// `vars = ["joint_pos", "joint_vel"]`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsSelection {
    /// Variable names, in the order their columns should appear.
    pub vars: Vec<String>,
}

impl ObsSelection {
    /// Resolves the names against `layout`; see [`ObsLayout::select`].
    pub fn resolve(&self, layout: &ObsLayout) -> Result<(ObsLayout, Vec<usize>), EnvError> {
        layout.select(&self.vars)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> ObsLayout {
        ObsLayout::from_pairs(&[("height", 1), ("joint_vel", 12), ("gravity", 3)]).unwrap()
    }

    #[test]
    fn ranges_follow_declaration_order() {
        let l = layout();
        assert_eq!(l.dim(), 16);
        assert_eq!(l.len(), 3);
        assert_eq!(l.range("height"), Some(0..1));
        assert_eq!(l.range("joint_vel"), Some(1..13));
        assert_eq!(l.range("gravity"), Some(13..16));
        assert_eq!(l.range("nope"), None);
        assert_eq!(l.names().collect::<Vec<_>>(), ["height", "joint_vel", "gravity"]);
    }

    #[test]
    fn columns_concatenate_in_requested_order() {
        let l = layout();
        assert_eq!(l.columns(&["gravity", "height"]).unwrap(), [13, 14, 15, 0]);
        let (sub, cols) = l.select(&["gravity", "joint_vel"]).unwrap();
        assert_eq!(sub.names().collect::<Vec<_>>(), ["gravity", "joint_vel"]);
        assert_eq!(sub.range("joint_vel"), Some(3..15));
        assert_eq!(cols.len(), sub.dim());
        assert_eq!(cols[..4], [13, 14, 15, 1]);
    }

    #[test]
    fn unknown_name_error_lists_known_names() {
        let err = layout().columns(&["height", "joint_pos"]).unwrap_err();
        assert_eq!(
            err,
            EnvError::UnknownVar {
                name: "joint_pos".into(),
                known: vec!["height".into(), "joint_vel".into(), "gravity".into()]
            }
        );
        let msg = err.to_string();
        assert!(msg.contains("`joint_pos`") && msg.contains("height, joint_vel, gravity"), "{msg}");
    }

    #[test]
    fn bad_selections_are_errors() {
        let l = layout();
        assert_eq!(l.columns::<&str>(&[]), Err(EnvError::EmptySelection));
        assert_eq!(l.columns(&["height", "height"]), Err(EnvError::DuplicateVar { name: "height".into() }));
    }

    #[test]
    fn bad_layouts_are_errors() {
        assert!(matches!(ObsLayout::from_pairs(&[("a", 0)]), Err(EnvError::Layout(m)) if m.contains("`a`")));
        assert!(matches!(ObsLayout::from_pairs(&[("", 1)]), Err(EnvError::Layout(_))));
        assert_eq!(ObsLayout::from_pairs(&[("a", 1), ("a", 2)]), Err(EnvError::DuplicateVar { name: "a".into() }));
        let clash = ObsLayout::numbered("random", 2).unwrap();
        assert!(matches!(clash.concat(&clash), Err(EnvError::DuplicateVar { name }) if name == "random_0"));
    }

    #[test]
    fn concat_and_numbered() {
        let l = layout().concat(&ObsLayout::numbered("random", 2).unwrap()).unwrap();
        assert_eq!(l.dim(), 18);
        assert_eq!(l.range("random_1"), Some(17..18));
    }

    #[test]
    fn selection_parses_from_toml_and_rejects_unknown_fields() {
        let sel: ObsSelection = toml::from_str(r#"vars = ["gravity", "height"]"#).unwrap();
        assert_eq!(sel.vars, ["gravity", "height"]);
        assert_eq!(sel.resolve(&layout()).unwrap().1, [13, 14, 15, 0]);
        let err = toml::from_str::<ObsSelection>("vars = []\nvar = [\"x\"]").unwrap_err();
        assert!(err.to_string().contains("unknown field"), "{err}");
    }
}
