//! Arrays and errors across the boundary: numpy (or any sequence) in, fixed
//! Rust arrays out with the argument named on a wrong length; Rust errors
//! as Python exceptions with their message.

use numpy::{AllowTypeChange, PyArrayLike1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// `name` as `N` finite floats: numpy arrays of f64 are read in place,
/// other dtypes and sequences converted once.
pub fn fixed<const N: usize>(name: &str, x: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<[f64; N]> {
    let view = x.as_array();
    if view.len() != N {
        return Err(PyValueError::new_err(format!("`{name}`: {} values, expected {N}", view.len())));
    }
    let mut out = [0.0; N];
    for (o, &v) in out.iter_mut().zip(view.iter()) {
        if !v.is_finite() {
            return Err(PyValueError::new_err(format!("`{name}`: non-finite value {v}")));
        }
        *o = v;
    }
    Ok(out)
}

/// A pipeline error as `OSError` when a file could not be read, else `ValueError`.
pub fn pipeline_err(e: mes_pipeline::PipelineError) -> PyErr {
    let message = e.to_string();
    let mut source: Option<&dyn std::error::Error> = Some(&e);
    while let Some(s) = source {
        if s.is::<std::io::Error>() {
            return PyOSError::new_err(message);
        }
        source = s.source();
    }
    PyValueError::new_err(message)
}
