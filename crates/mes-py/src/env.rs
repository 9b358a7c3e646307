//! `mes._mes.Env`: the env of a run config, with `[env]` overrides, for
//! the gymnasium wrapper in `python/mes/envs.py`.

use std::path::{Path, PathBuf};

use mes_pipeline::{LayoutEnv, RunConfig};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::pipeline_err;

/// gymnasium's `(obs, reward, terminated, truncated, info)`.
type StepResult<'py> = (Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>);

/// A run config's env. Not thread-safe: one per Python thread.
#[pyclass(name = "Env", module = "mes._mes", unsendable)]
pub struct PyEnv {
    env: Box<dyn LayoutEnv>,
    names: Vec<String>,
    action: Vec<f32>,
}

impl std::fmt::Debug for PyEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PyEnv").field("observation", &self.names).finish_non_exhaustive()
    }
}

/// Sets `overrides`' keys into `table`, recursing into tables, so
/// `{"sim": {"episode_s": 5}}` changes one field and keeps the rest.
fn merge(table: &mut toml::Table, overrides: toml::Table, at: &str) {
    for (key, value) in overrides {
        match (table.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(v)) => merge(inner, v, &format!("{at}.{key}")),
            (_, v) => {
                table.insert(key, v);
            }
        }
    }
}

/// The run config at `path` with `overrides` (JSON of a table) merged into `[env]`.
pub fn config_with(path: &Path, overrides: &str) -> PyResult<RunConfig> {
    let text =
        std::fs::read_to_string(path).map_err(|e| PyOSError::new_err(format!("reading {}: {e}", path.display())))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    let json: serde_json::Value =
        serde_json::from_str(overrides).map_err(|e| PyValueError::new_err(format!("env overrides: {e}")))?;
    let overrides: toml::Table = toml::Table::try_from(&json)
        .map_err(|e| PyValueError::new_err(format!("env overrides {overrides}: not a TOML table ({e})")))?;
    let env = table
        .entry("env")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .ok_or_else(|| PyValueError::new_err(format!("{}: field `env` is not a table", path.display())))?;
    merge(env, overrides, "env");
    let merged = toml::to_string(&table).map_err(|e| PyValueError::new_err(e.to_string()))?;
    RunConfig::parse(&merged, path).map_err(pipeline_err)
}

#[pymethods]
impl PyEnv {
    /// The env of the run config at `config` (its `[env]` section), with
    /// `overrides`, a JSON object merged into `[env]` field by field.
    #[new]
    #[pyo3(signature = (config, overrides = "{}"))]
    fn new(config: PathBuf, overrides: &str) -> PyResult<Self> {
        let run = config_with(&config, overrides)?;
        let env = run.make_env().map_err(pipeline_err)?;
        let names = env.layout().column_names();
        let action = vec![0.0; env.action_space().dim()];
        Ok(Self { env, names, action })
    }

    /// Observation column names, in order.
    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// `(low, high)` of the observation box (float32).
    #[getter]
    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let s = self.env.observation_space();
        (PyArray1::from_slice(py, s.low()), PyArray1::from_slice(py, s.high()))
    }

    /// `(low, high)` of the action box (float32).
    #[getter]
    fn action_bounds<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let s = self.env.action_space();
        (PyArray1::from_slice(py, s.low()), PyArray1::from_slice(py, s.high()))
    }

    /// Starts an episode; the same seed gives the same episode.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.env.reset(seed))
    }

    /// One step: `(obs, reward, terminated, truncated, info)`, where info
    /// holds the weighted reward terms (`reward_terms`) and `unstable`
    /// (the simulation blew up and the episode is over).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyArrayLike1<'py, f32, AllowTypeChange>,
    ) -> PyResult<StepResult<'py>> {
        let view = action.as_array();
        if view.len() != self.action.len() {
            return Err(PyValueError::new_err(format!(
                "`action`: {} values, expected {}",
                view.len(),
                self.action.len()
            )));
        }
        for (a, &v) in self.action.iter_mut().zip(view.iter()) {
            *a = v;
        }
        let st = self.env.step(&self.action);
        let info = PyDict::new(py);
        let terms = PyDict::new(py);
        for (name, value) in &st.info.reward_terms {
            terms.set_item(name.as_ref(), value)?;
        }
        info.set_item("reward_terms", terms)?;
        info.set_item("unstable", st.info.unstable)?;
        Ok((PyArray1::from_vec(py, st.obs), st.reward, st.terminated, st.truncated, info))
    }
}
