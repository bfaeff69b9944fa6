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

conv::table_class!(PyParams, Params, "Params", {
    /// Reads overrides of the defaults from a `.toml` or `.json` file.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        Params::from_path(&path).map(PyParams).map_err(to_py)
    }

    /// The config as a JSON document (a valid config file).
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.0).unwrap_or_default()
    }

    /// The body weight m_body * g (N): the unit "bw".
    #[getter]
    #[allow(non_snake_case)]
    fn weight_N(&self) -> f64 {
        self.0.weight_N()
    }
});

/// The parameters given, or the defaults.
pub fn or_default(params: Option<&PyParams>) -> Params {
    params.map_or_else(Params::default, |p| p.0.clone())
}
