//! `mes.Controller`: mes-pipeline's [`Controller`] for Python.

use std::path::PathBuf;

use mes_pipeline::Controller;
use mes_sim::{RawSignals, TickInput};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{fixed, pipeline_err};

type Arg<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// A trained quadruped policy as the on-robot stack: the 25 Hz policy, the
/// Butterworth filters and the 400 Hz PD law of eq. 1. Measurements are
/// named as the state catalogue names them, in SI units, body frame.
#[pyclass(name = "Controller", module = "mes._mes")]
#[derive(Debug)]
pub struct PyController {
    inner: Controller,
}

/// One tick's measurements from keyword arguments.
#[allow(clippy::too_many_arguments)]
fn tick_input(
    joint_pos: &Arg<'_>,
    joint_vel: &Arg<'_>,
    base_lin_vel: &Arg<'_>,
    base_ang_vel: &Arg<'_>,
    gravity: &Arg<'_>,
    base_height: f64,
    foot_force: Option<&Arg<'_>>,
) -> PyResult<TickInput> {
    if !base_height.is_finite() {
        return Err(PyValueError::new_err(format!("`base_height`: non-finite value {base_height}")));
    }
    Ok(TickInput {
        q: fixed("joint_pos", joint_pos)?,
        qdot: fixed("joint_vel", joint_vel)?,
        signals: RawSignals {
            lin_vel: fixed("base_lin_vel", base_lin_vel)?,
            ang_vel: fixed("base_ang_vel", base_ang_vel)?,
            gravity: fixed("gravity", gravity)?,
            height: base_height,
            torque: [0.0; 12],
            foot_force: foot_force.map(|f| fixed("foot_force", f)).transpose()?.unwrap_or([0.0; 4]),
        },
    })
}

#[pymethods]
impl PyController {
    /// Loads a shipped expert, MES policy, run or checkpoint directory.
    #[staticmethod]
    fn load(dir: PathBuf) -> PyResult<Self> {
        Ok(Self { inner: Controller::load(&dir).map_err(pipeline_err)? })
    }

    /// The joints in the order of `joint_pos`, `joint_vel` and the torques.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names().to_vec()
    }

    /// The policy's observation columns, in order.
    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.inner.observation_names().to_vec()
    }

    /// PD ticks per policy step (16 at 25 Hz / 400 Hz).
    #[getter]
    fn ticks_per_step(&self) -> usize {
        self.inner.ticks_per_step()
    }

    /// The directory the policy was loaded from.
    #[getter]
    fn path(&self) -> String {
        self.inner.dir().display().to_string()
    }

    /// Where the gait phase clock starts at the next reset, s.
    fn set_start_time(&mut self, start_time_s: f64) -> PyResult<()> {
        if !start_time_s.is_finite() {
            return Err(PyValueError::new_err(format!("`start_time_s`: non-finite value {start_time_s}")));
        }
        self.inner.set_start_time(start_time_s);
        Ok(())
    }

    /// Per-joint torque limits, N m (the URDF's until set).
    fn set_torque_limits(&mut self, limits: Arg<'_>) -> PyResult<()> {
        self.inner.set_torque_limits(&fixed("limits", &limits)?).map_err(pipeline_err)
    }

    /// Starts an episode: the filters settle on these measurements.
    /// `action` (12 values in [-1, 1]) sets the observation's previous
    /// action; by default the action that holds the measured pose.
    #[pyo3(signature = (*, joint_pos, joint_vel, base_lin_vel, base_ang_vel, gravity, base_height, foot_force=None, action=None))]
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        joint_pos: Arg<'_>,
        joint_vel: Arg<'_>,
        base_lin_vel: Arg<'_>,
        base_ang_vel: Arg<'_>,
        gravity: Arg<'_>,
        base_height: f64,
        foot_force: Option<Arg<'_>>,
        action: Option<Arg<'_>>,
    ) -> PyResult<()> {
        let input = tick_input(
            &joint_pos,
            &joint_vel,
            &base_lin_vel,
            &base_ang_vel,
            &gravity,
            base_height,
            foot_force.as_ref(),
        )?;
        match action {
            Some(a) => self.inner.reset_to(&input, fixed("action", &a)?),
            None => self.inner.reset(&input),
        }
        Ok(())
    }

    /// One 400 Hz tick: the joint torques to apply, N m. With `out` (a
    /// float64 array of 12) the torques are written there and it is returned.
    #[pyo3(signature = (*, joint_pos, joint_vel, base_lin_vel, base_ang_vel, gravity, base_height, foot_force=None, out=None))]
    #[allow(clippy::too_many_arguments)]
    fn tick<'py>(
        &mut self,
        py: Python<'py>,
        joint_pos: Arg<'py>,
        joint_vel: Arg<'py>,
        base_lin_vel: Arg<'py>,
        base_ang_vel: Arg<'py>,
        gravity: Arg<'py>,
        base_height: f64,
        foot_force: Option<Arg<'py>>,
        out: Option<Bound<'py, PyArray1<f64>>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let input = tick_input(
            &joint_pos,
            &joint_vel,
            &base_lin_vel,
            &base_ang_vel,
            &gravity,
            base_height,
            foot_force.as_ref(),
        )?;
        let tau = self.inner.tick(&input);
        match out {
            Some(out) => {
                {
                    let mut w = out.readwrite();
                    let slice = w.as_slice_mut().map_err(|e| PyValueError::new_err(format!("`out`: {e}")))?;
                    if slice.len() != tau.len() {
                        return Err(PyValueError::new_err(format!("`out`: {} values, expected 12", slice.len())));
                    }
                    slice.copy_from_slice(tau);
                }
                Ok(out)
            }
            None => Ok(PyArray1::from_slice(py, tau)),
        }
    }

    /// The observation of the last policy step (float32).
    #[getter]
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.inner.observation())
    }

    /// The last action, [-1, 1] units.
    #[getter]
    fn action<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.action())
    }

    fn __repr__(&self) -> String {
        format!("Controller.load({:?})", self.inner.dir().display().to_string())
    }
}

/// Runs the policy in `dir` in its own rapier env from `seed` for up to
/// `steps` policy steps and returns every 400 Hz tick: the measurements
/// (named as `Controller.tick` takes them, one row per tick), the torques the
/// env applied (`torque`), and `start_time_s`, `start_action` and
/// `torque_limit` for replaying it through a `Controller`.
#[pyfunction]
pub fn record_episode<'py>(py: Python<'py>, dir: PathBuf, seed: u64, steps: usize) -> PyResult<Bound<'py, PyDict>> {
    let rec = mes_pipeline::record_episode(&dir, seed, steps).map_err(pipeline_err)?;
    let rows = |f: &dyn Fn(&mes_sim::TickRecord) -> Vec<f64>| -> Vec<Vec<f64>> { rec.ticks.iter().map(f).collect() };
    let out = PyDict::new(py);
    let table = |name: &str, r: Vec<Vec<f64>>| -> PyResult<()> { out.set_item(name, PyArray2::from_vec2(py, &r)?) };
    table("joint_pos", rows(&|t| t.input.q.to_vec()))?;
    table("joint_vel", rows(&|t| t.input.qdot.to_vec()))?;
    table("base_lin_vel", rows(&|t| t.input.signals.lin_vel.to_vec()))?;
    table("base_ang_vel", rows(&|t| t.input.signals.ang_vel.to_vec()))?;
    table("gravity", rows(&|t| t.input.signals.gravity.to_vec()))?;
    table("foot_force", rows(&|t| t.input.signals.foot_force.to_vec()))?;
    table("torque", rows(&|t| t.tau.to_vec()))?;
    let heights: Vec<f64> = rec.ticks.iter().map(|t| t.input.signals.height).collect();
    out.set_item("base_height", PyArray1::from_vec(py, heights))?;
    out.set_item("start_time_s", rec.start_time_s)?;
    out.set_item("start_action", PyArray1::from_slice(py, &rec.start_action))?;
    out.set_item("torque_limit", PyArray1::from_slice(py, &rec.torque_limit))?;
    Ok(out)
}
