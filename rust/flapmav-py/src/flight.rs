//! Flights of the baseline controllers, their gains and limits, and the maneuvers.

use flapmav_core::control::{FlightConfig, CONTROLLERS};
use flapmav_core::flight::LOG_COLUMNS;
use flapmav_core::maneuver::{Maneuver, Reference};
use flapmav_core::task::MANEUVERS;
use flapmav_core::{Error, Record};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::to_py;
use crate::params::{or_default, PyParams};

/// Everything of a flight that is not the model: the baselines' gains and the lost-control
/// limits (`rust/flapmav-core/config/flight.toml` holds the defaults).
///
/// `FlightConfig(**sections)` starts from the defaults and replaces whole sections
/// (`pitch`, `mim`, `scfm`, `limits`: dicts of all their fields, as in `to_dict()`);
/// `FlightConfig.from_file(path)` reads a TOML file over the defaults (a section or key it
/// leaves out keeps its default).
#[pyclass(frozen, module = "flapmav_env._core", name = "FlightConfig")]
#[derive(Clone)]
pub struct PyFlightConfig(pub FlightConfig);

#[pymethods]
impl PyFlightConfig {
    #[new]
    #[pyo3(signature = (**sections))]
    fn new(sections: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut given = Vec::new();
        for (k, v) in sections.iter().flat_map(|d| d.iter()) {
            let name: String = k.extract()?;
            let value = conv::to_json(&name, &v)?;
            given.push((name, value));
        }
        FlightConfig::default().with_sections(given).map(PyFlightConfig).map_err(to_py)
    }

    /// Reads a flight config from a TOML file over the defaults: a section or key the file
    /// leaves out keeps its default.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        FlightConfig::from_path(&path).map(PyFlightConfig).map_err(to_py)
    }

    /// Every section as a dict of plain Python values.
    fn to_dict(&self, py: Python<'_>) -> PyResult<PyObject> {
        conv::serde_to_py(py, &self.0)
    }

    /// The config as a JSON document.
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.0).unwrap_or_default()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.0 == other.0
    }

    fn __repr__(&self) -> String {
        let changed = if self.0 == FlightConfig::default() { "" } else { "..." };
        format!("FlightConfig({changed})")
    }
}

/// The flight config given, or the default one.
pub fn or_default_flight(flight: Option<&PyFlightConfig>) -> FlightConfig {
    flight.map_or_else(FlightConfig::default, |f| f.0.clone())
}

/// The reference of a maneuver (a built-in name or a waypoint file) at the times `t` (s):
/// a dict of arrays `x_m`, `y_m`, `z_m`, `vx_mps`, `vy_mps`, `vz_mps`, and its default
/// duration (s).
#[pyfunction]
fn maneuver_reference<'py>(
    py: Python<'py>,
    maneuver: &str,
    t: &Bound<'py, PyArray1<f64>>,
) -> PyResult<(Bound<'py, PyDict>, f64)> {
    let t = conv::readonly("t", t)?;
    let m = Maneuver::named(maneuver).map_err(to_py)?;
    let refs: Vec<Reference> = t.as_slice()?.iter().map(|&t| m.reference(t)).collect();
    Ok((conv::columns(py, Reference::COLUMNS, &refs)?, m.duration))
}

/// Flies a maneuver (a name of `MANEUVERS` or a waypoint `.toml`/`.csv` file) with a baseline
/// controller (one of `CONTROLLERS`) from the hover start. Returns the maneuver's name, the
/// summary (a dict) and, if `record`, the history: a dict of arrays with one entry per stroke
/// cycle, the columns of `LOG_COLUMNS`.
#[pyfunction]
#[pyo3(signature = (controller, maneuver, *, duration_s, params, flight, record))]
fn fly<'py>(
    py: Python<'py>,
    controller: &str,
    maneuver: &str,
    duration_s: Option<f64>,
    params: Option<&PyParams>,
    flight: Option<&PyFlightConfig>,
    record: bool,
) -> PyResult<(String, PyObject, Bound<'py, PyDict>)> {
    let (p, cfg) = (or_default(params), or_default_flight(flight));
    let (m, log) = py
        .allow_threads(|| -> Result<_, Error> {
            flapmav_core::flight::fly(&p, &cfg, controller, maneuver, duration_s, record)
        })
        .map_err(to_py)?;
    Ok((m.name, conv::serde_to_py(py, &log.summary)?, conv::columns(py, &LOG_COLUMNS, &log.samples)?))
}

/// The controller table: per baseline controller its name, the actuation it flies through an
/// environment, the flight config's sections that hold its gains, and its doc.
fn controller_table(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    CONTROLLERS
        .iter()
        .map(|c| {
            conv::py_dict!(py, "name" => c.name, "actuation" => c.actuation.name(), "gains" => c.gains.to_vec(),
                "doc" => c.doc)
        })
        .collect()
}

/// Registers this domain's classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyFlightConfig>()?;
    m.add_function(wrap_pyfunction!(maneuver_reference, m)?)?;
    m.add_function(wrap_pyfunction!(fly, m)?)?;
    m.add("MANEUVERS", MANEUVERS.to_vec())?;
    m.add("CONTROLLERS", CONTROLLERS.iter().map(|c| c.name).collect::<Vec<_>>())?;
    m.add("CONTROLLER_TABLE", controller_table(py)?)?;
    m.add("MAX_DURATION_S", flapmav_core::flight::MAX_DURATION_S)?;
    m.add("LOG_COLUMNS", conv::column_table(py, &LOG_COLUMNS)?)?;
    m.add("REFERENCE_COLUMNS", conv::column_table(py, Reference::COLUMNS)?)?;
    Ok(())
}
