//! `Params`: the model's one config, with the core's field table.

use flapmav_core::{Params, Table};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::to_py;

/// Every parameter of the model (MODEL.md §1), with the defaults of the Rust core.
///
/// `Params(**overrides)` starts from the defaults; `Params.from_file(path)` reads a TOML
/// or JSON file. Fields are read as attributes; `Params.fields()` documents them.
#[pyclass(frozen, module = "flapmav_env._core", name = "Params")]
#[derive(Clone)]
pub struct PyParams(pub Params);

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        conv::with_overrides(&Params::default(), overrides).map(PyParams)
    }

    /// Reads overrides of the defaults from a `.toml` or `.json` file.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        Params::from_path(&path).map(PyParams).map_err(to_py)
    }

    /// A copy with some fields changed.
    #[pyo3(signature = (**overrides))]
    fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        conv::with_overrides(&self.0, overrides).map(PyParams)
    }

    /// Every field as a dict of plain Python numbers.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        conv::to_py_dict(py, &self.0.to_map())
    }

    /// The config as a JSON document (a valid config file).
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.0).unwrap_or_default()
    }

    /// The table of fields: name, unit, doc, allowed range and default.
    #[staticmethod]
    fn fields(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
        conv::fields::<Params>(py)
    }

    /// The body weight m_body * g (N): the unit "bw".
    #[getter]
    #[allow(non_snake_case)]
    fn weight_N(&self) -> f64 {
        self.0.weight_N()
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<PyObject> {
        conv::field(py, "Params", &self.0, name)
    }

    fn __dir__(slf: &Bound<'_, Self>) -> PyResult<Vec<String>> {
        conv::dir_with(slf.as_any(), Params::FIELDS.iter().map(|f| f.name))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.0 == other.0
    }

    fn __repr__(&self) -> String {
        conv::table_repr("Params", &self.0)
    }
}

/// The parameters given, or the defaults.
pub fn or_default(params: Option<&PyParams>) -> Params {
    params.map_or_else(Params::default, |p| p.0.clone())
}
