//! The one place where errors become Python exceptions.

use flapmav_core::Error;
use pyo3::exceptions::{PyAttributeError, PyTypeError, PyValueError};
use pyo3::PyErr;

/// Every core error is about the caller's input, so it is a `ValueError`.
pub fn to_py(e: Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A value that is not finite where JSON needs a number: a `ValueError`.
pub fn not_finite(name: &str, x: f64) -> PyErr {
    PyValueError::new_err(format!("{name} = {x:?} is not a finite number"))
}

/// A value of a type that no config field takes: a `TypeError`.
pub fn wrong_type(name: &str, type_name: &str) -> PyErr {
    PyTypeError::new_err(format!("{name}: expected a number, a string, a list or None, got {type_name}"))
}

/// An attribute that a class does not have: an `AttributeError`, so that `hasattr` works.
pub fn no_attribute(class: &str, name: &str) -> PyErr {
    PyAttributeError::new_err(format!("{class} has no field {name:?}"))
}
