//! `SelectObs`: emits only chosen state variables of an env.

use crate::{BoxSpace, Catalogue, Env, EnvError, ObsLayout, ObsSelection, Step};

/// Emits the columns of the named variables only, in the order requested,
/// with the observation space and layout cut to match.
#[derive(Clone, Debug)]
pub struct SelectObs<E> {
    inner: E,
    /// Inner column feeding each output column.
    columns: Vec<usize>,
    obs_space: BoxSpace,
    layout: ObsLayout,
}

impl<E: Env + Catalogue> SelectObs<E> {
    /// Fails on an unknown, repeated or empty selection (see
    /// [`ObsLayout::select`]) or an inner layout that does not match the
    /// inner observation space.
    pub fn new<S: AsRef<str>>(inner: E, names: &[S]) -> Result<Self, EnvError> {
        let (layout_dim, obs_dim) = (inner.layout().dim(), inner.observation_space().dim());
        if layout_dim != obs_dim {
            return Err(EnvError::LayoutMismatch { layout_dim, obs_dim });
        }
        let (layout, columns) = inner.layout().select(names)?;
        let obs_space = inner.observation_space().select(&columns)?;
        Ok(Self { inner, columns, obs_space, layout })
    }

    /// [`SelectObs::new`] from a config's selection.
    pub fn from_selection(inner: E, selection: &ObsSelection) -> Result<Self, EnvError> {
        Self::new(inner, &selection.vars)
    }
}

impl<E> SelectObs<E> {
    /// The inner env's column behind each output column.
    pub fn columns(&self) -> &[usize] {
        &self.columns
    }

    /// The wrapped env.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// The wrapped env, mutably.
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Unwraps the env.
    pub fn into_inner(self) -> E {
        self.inner
    }

    fn cut(&self, obs: &[f32]) -> Vec<f32> {
        self.columns.iter().map(|&c| obs[c]).collect()
    }
}

impl<E: Env> Env for SelectObs<E> {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        let obs = self.inner.reset(seed);
        self.cut(&obs)
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let mut step = self.inner.step(action);
        step.obs = self.cut(&step.obs);
        step
    }

    fn begin_epoch(&mut self, epoch: usize) {
        self.inner.begin_epoch(epoch);
    }
}

impl<E> Catalogue for SelectObs<E> {
    fn layout(&self) -> &ObsLayout {
        &self.layout
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::Toy;
    use crate::{Pendulum, RandomInputs, check_env};

    #[test]
    fn emits_requested_columns_in_requested_order() {
        let mut plain = Pendulum::v1();
        let mut sel = SelectObs::new(Pendulum::v1(), &["theta_dot", "cos_theta"]).unwrap();
        assert_eq!(sel.columns(), [2, 0]);
        assert_eq!(sel.observation_space().high(), [8.0, 1.0]);
        assert_eq!(sel.layout().names().collect::<Vec<_>>(), ["theta_dot", "cos_theta"]);
        let (full, cut) = (plain.reset(Some(4)), sel.reset(Some(4)));
        assert_eq!(cut, [full[2], full[0]]);
        for _ in 0..5 {
            let (a, b) = (plain.step(&[1.0]), sel.step(&[1.0]));
            assert_eq!(b.obs, [a.obs[2], a.obs[0]]);
            assert_eq!((b.reward, b.info), (a.reward, a.info));
        }
    }

    #[test]
    fn multi_column_variables_keep_their_width() {
        let mut sel = SelectObs::new(Toy::new(None), &["vel"]).unwrap();
        sel.reset(Some(0));
        assert_eq!(sel.step(&[0.5]).obs, [0.5, -0.5]);
    }

    #[test]
    fn selects_random_inputs_by_name() {
        let env = RandomInputs::new(Pendulum::v1(), 3).unwrap();
        let mut sel = SelectObs::new(env, &["random_1", "sin_theta"]).unwrap();
        assert_eq!(sel.columns(), [4, 1]);
        check_env(&mut sel, 2).unwrap();
    }

    #[test]
    fn unknown_name_is_an_error_naming_it() {
        let err = SelectObs::new(Pendulum::v1(), &["theta"]).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("`theta`") && msg.contains("cos_theta, sin_theta, theta_dot"), "{msg}");
    }

    #[test]
    fn from_toml_selection() {
        let sel: ObsSelection = toml::from_str(r#"vars = ["sin_theta"]"#).unwrap();
        let mut env = SelectObs::from_selection(Pendulum::v1(), &sel).unwrap();
        assert_eq!(env.observation_space().dim(), 1);
        check_env(&mut env, 0).unwrap();
    }
}
