//! `flapmav_env._core`: the thin PyO3 layer over `flapmav-core`.
//!
//! Each function borrows its arguments, calls the core (with the GIL released where the
//! work is large) and converts the result. No physics lives here.

mod conv;
mod errors;

use flapmav_core as core;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyAttributeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use errors::to_py;

/// Every parameter of the model (MODEL.md §1), with the defaults of the Rust core.
///
/// `Params(**overrides)` starts from the defaults; `Params.from_file(path)` reads a TOML
/// or JSON file. Fields are read as attributes; `Params.fields()` documents them.
#[pyclass(frozen, module = "flapmav_env._core", name = "Params")]
#[derive(Clone)]
pub struct PyParams(pub core::Params);

impl PyParams {
    fn as_json(&self) -> serde_json::Map<String, Value> {
        match serde_json::to_value(&self.0) {
            Ok(Value::Object(m)) => m,
            _ => unreachable!("Params serialises to an object"),
        }
    }

    /// `base` with the overrides applied one by one, so an error names the key at fault.
    fn with_overrides(base: &core::Params, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut map = PyParams(base.clone()).as_json();
        if let Some(kw) = overrides {
            for (k, v) in kw.iter() {
                let key: String = k.extract()?;
                let Some(info) = core::FIELDS.iter().find(|f| f.name == key) else {
                    let names: Vec<_> = core::FIELDS.iter().map(|f| f.name).collect();
                    return Err(PyValueError::new_err(format!(
                        "unknown parameter {key:?}; the parameters are: {}",
                        names.join(", ")
                    )));
                };
                if let Ok(x) = v.extract::<f64>() {
                    if !x.is_finite() {
                        // JSON holds no NaN or infinity: refuse them here, with the field's range.
                        return Err(to_py(core::Error::OutOfRange {
                            name: key,
                            value: x,
                            range: info.range,
                            unit: info.unit,
                        }));
                    }
                }
                let value = conv::to_json(&key, &v)?;
                map.insert(key.clone(), value.clone());
                serde_json::from_value::<core::Params>(Value::Object(map.clone())).map_err(|e| {
                    PyValueError::new_err(format!(
                        "{key} = {value}: {e}; the allowed range is {} ({})",
                        info.range, info.unit
                    ))
                })?;
            }
        }
        let p: core::Params =
            serde_json::from_value(Value::Object(map)).map_err(|e| PyValueError::new_err(e.to_string()))?;
        p.validate().map_err(to_py)?;
        Ok(PyParams(p))
    }
}

#[pymethods]
impl PyParams {
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Self::with_overrides(&core::Params::default(), overrides)
    }

    /// Reads overrides of the defaults from a `.toml` or `.json` file.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        core::Params::from_path(&path).map(PyParams).map_err(to_py)
    }

    /// A copy with some fields changed.
    #[pyo3(signature = (**overrides))]
    fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Self::with_overrides(&self.0, overrides)
    }

    /// Every field as a dict of plain Python numbers.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        conv::to_py_dict(py, &self.as_json())
    }

    /// The config as a JSON document (a valid config file).
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.0).unwrap_or_default()
    }

    /// The table of fields: name, unit, doc, allowed range and default.
    #[staticmethod]
    fn fields<'py>(py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let defaults = PyParams(core::Params::default()).as_json();
        core::FIELDS
            .iter()
            .map(|f| {
                let d = PyDict::new(py);
                d.set_item("name", f.name)?;
                d.set_item("unit", f.unit)?;
                d.set_item("doc", f.doc)?;
                d.set_item("range", f.range.to_string())?;
                d.set_item("default", conv::to_py(py, &defaults[f.name])?)?;
                Ok(d)
            })
            .collect()
    }

    /// The body weight m_body * g (N): the unit "bw".
    #[getter(weight_N)]
    fn weight(&self) -> f64 {
        self.0.weight()
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<PyObject> {
        match self.as_json().get(name) {
            Some(v) => conv::to_py(py, v),
            None => Err(PyAttributeError::new_err(format!("Params has no field {name:?}"))),
        }
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.0 == other.0
    }

    fn __repr__(&self) -> String {
        let defaults = PyParams(core::Params::default()).as_json();
        let changed: Vec<String> = self
            .as_json()
            .into_iter()
            .filter(|(k, v)| defaults.get(k) != Some(v))
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        format!("Params({})", changed.join(", "))
    }
}

/// Stroke-averaged forces (N, right wing, body axes) and powers (W) over one periodic cycle.
#[pyclass(frozen, module = "flapmav_env._core", name = "StrokeAverages")]
pub struct PyStrokeAverages(core::StrokeAverages);

#[pymethods]
impl PyStrokeAverages {
    /// Mean lift (N), along body z.
    #[getter(lift_N)]
    fn lift(&self) -> f64 {
        self.0.lift
    }
    /// Mean forward thrust (N), along body x.
    #[getter(thrust_N)]
    fn thrust(&self) -> f64 {
        self.0.thrust
    }
    /// Mean outward force (N), away from the body's mid-plane.
    #[getter(lateral_N)]
    fn lateral(&self) -> f64 {
        self.0.lateral
    }
    /// Mean stroke power (W).
    #[getter(stroke_power_W)]
    fn stroke_power(&self) -> f64 {
        self.0.stroke_power
    }
    /// Mean impedance-actuator power (W).
    #[getter(impedance_power_W)]
    fn impedance_power(&self) -> f64 {
        self.0.impedance_power
    }
    /// Smallest pitch angle over the cycle (rad).
    #[getter]
    fn pitch_min(&self) -> f64 {
        self.0.pitch_min
    }
    /// Largest pitch angle over the cycle (rad).
    #[getter]
    fn pitch_max(&self) -> f64 {
        self.0.pitch_max
    }
    fn __repr__(&self) -> String {
        let a = &self.0;
        format!(
            "StrokeAverages(lift_N={:.6e}, thrust_N={:.6e}, lateral_N={:.6e}, stroke_power_W={:.6e}, impedance_power_W={:.3e}, pitch_min={:.6}, pitch_max={:.6})",
            a.lift, a.thrust, a.lateral, a.stroke_power, a.impedance_power, a.pitch_min, a.pitch_max
        )
    }
}

/// The hover trim: k_op and the lift peak (MODEL.md §5).
#[pyclass(frozen, module = "flapmav_env._core", name = "Trim")]
pub struct PyTrim(core::Trim);

#[pymethods]
impl PyTrim {
    /// k_op (N*m/rad): two wings lift one body weight, on the stiff side of the peak.
    #[getter]
    fn k_op(&self) -> f64 {
        self.0.k_op
    }
    /// Lift of one wing at k_op (N).
    #[getter(lift_N)]
    fn lift(&self) -> f64 {
        self.0.lift
    }
    /// The stiffness of largest lift (N*m/rad).
    #[getter]
    fn k_peak(&self) -> f64 {
        self.0.k_peak
    }
    /// The largest lift of one wing (N).
    #[getter(peak_lift_N)]
    fn peak_lift(&self) -> f64 {
        self.0.peak_lift
    }
    fn __repr__(&self) -> String {
        format!(
            "Trim(k_op={:.6e}, lift_N={:.6e}, k_peak={:.6e}, peak_lift_N={:.6e})",
            self.0.k_op, self.0.lift, self.0.k_peak, self.0.peak_lift
        )
    }
}

fn params_or_default(params: Option<&PyParams>) -> core::Params {
    params.map_or_else(core::Params::default, |p| p.0.clone())
}

fn stroke_of(
    p: &core::Params,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    bias: Option<f64>,
) -> core::Stroke {
    let n = p.nominal_stroke();
    core::Stroke {
        amplitude: amplitude.unwrap_or(n.amplitude),
        omega: omega.unwrap_or(n.omega),
        split: split.unwrap_or(n.split),
        bias: bias.unwrap_or(n.bias),
    }
}

/// Stroke averages of one wing, body fixed (MODEL.md §5). Angles in rad, k_rot in N*m/rad;
/// a stroke field left as None takes its nominal value from `params`.
#[pyfunction]
#[pyo3(signature = (krot, psi0 = 0.0, *, bias = None, amplitude = None, omega = None, split = None, params = None))]
#[allow(clippy::too_many_arguments)]
fn stroke_average(
    py: Python<'_>,
    krot: f64,
    psi0: f64,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
) -> PyResult<PyStrokeAverages> {
    let p = params_or_default(params);
    let cmd = core::WingCommand {
        impedance: core::ImpedanceCommand { krot, psi0 },
        stroke: stroke_of(&p, amplitude, omega, split, bias),
    };
    py.allow_threads(|| core::stroke_average(&p, &cmd)).map(PyStrokeAverages).map_err(to_py)
}

/// A named column of a batch result.
type Column = (&'static str, fn(&core::StrokeAverages) -> f64);

/// Stroke averages for arrays of k_rot and psi0 (same length), in parallel over `threads`
/// threads (0: all cores) with the GIL released. Returns a dict of arrays named like the
/// fields of `StrokeAverages`.
#[pyfunction]
#[pyo3(signature = (krot, psi0, *, bias = None, amplitude = None, omega = None, split = None, params = None, threads = 0))]
#[allow(clippy::too_many_arguments)]
fn stroke_average_batch<'py>(
    py: Python<'py>,
    krot: PyReadonlyArray1<'py, f64>,
    psi0: PyReadonlyArray1<'py, f64>,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = params_or_default(params);
    let stroke = stroke_of(&p, amplitude, omega, split, bias);
    let (krot, psi0) = (krot.as_slice()?, psi0.as_slice()?);
    if krot.len() != psi0.len() {
        return Err(PyValueError::new_err(format!(
            "krot and psi0 differ in length: {} and {}",
            krot.len(),
            psi0.len()
        )));
    }
    let cmds: Vec<_> = krot
        .iter()
        .zip(psi0)
        .map(|(&krot, &psi0)| core::WingCommand { impedance: core::ImpedanceCommand { krot, psi0 }, stroke })
        .collect();
    let out = py.allow_threads(|| core::stroke_average_batch(&p, &cmds, threads)).map_err(to_py)?;
    let d = PyDict::new(py);
    let columns: [Column; 7] = [
        ("lift_N", |a| a.lift),
        ("thrust_N", |a| a.thrust),
        ("lateral_N", |a| a.lateral),
        ("stroke_power_W", |a| a.stroke_power),
        ("impedance_power_W", |a| a.impedance_power),
        ("pitch_min", |a| a.pitch_min),
        ("pitch_max", |a| a.pitch_max),
    ];
    for (name, get) in columns {
        d.set_item(name, PyArray1::from_iter(py, out.iter().map(get)))?;
    }
    Ok(d)
}

/// Solves the hover trim k_op (MODEL.md §5).
#[pyfunction]
#[pyo3(signature = (params = None))]
fn trim(py: Python<'_>, params: Option<&PyParams>) -> PyResult<PyTrim> {
    let p = params_or_default(params);
    py.allow_threads(|| core::trim(&p)).map(PyTrim).map_err(to_py)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<PyStrokeAverages>()?;
    m.add_class::<PyTrim>()?;
    m.add_function(wrap_pyfunction!(stroke_average, m)?)?;
    m.add_function(wrap_pyfunction!(stroke_average_batch, m)?)?;
    m.add_function(wrap_pyfunction!(trim, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
