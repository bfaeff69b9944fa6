//! The one place where core errors become Python exceptions.

use flapmav_core::Error;
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

/// Every core error is about the caller's input, so it is a `ValueError`.
pub fn to_py(e: Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}
