//! mes-py: the Python module `mes._mes` (PyO3), wrapped by the pure-Python
//! package in `python/mes` (`import mes`).
//!
//! - [`controller::PyController`] (`mes.Controller`): a shipped expert, MES
//!   policy or checkpoint as the on-robot stack of section 3.1, mes-pipeline's
//!   [`mes_pipeline::Controller`]: raw measurements of one 400 Hz tick in,
//!   torques out.
//! - [`env::PyEnv`] (`mes._mes.Env`): any run config's env (pendulum,
//!   quadruped, dual arm), behind `mes.make` as a `gymnasium.Env`.
//!
//! Errors are Python exceptions carrying the Rust message (`ValueError` for
//! bad input, `OSError` for files).

use pyo3::prelude::*;

mod controller;
mod convert;
mod env;

/// The workspace root that configs' relative paths resolve against (this
/// checkout: the wheel runs its configs and assets in place).
#[pyfunction]
fn workspace_root() -> String {
    mes_pipeline::workspace_root().display().to_string()
}

#[pymodule]
fn _mes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<controller::PyController>()?;
    m.add_class::<env::PyEnv>()?;
    m.add_function(wrap_pyfunction!(workspace_root, m)?)?;
    m.add_function(wrap_pyfunction!(controller::record_episode, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
