//! One wing with the body fixed (stroke averages, the hover trim) and the vehicle's state.

use flapmav_core::response::{CycleResponse, Excitation, MovingResponse, ResponseSetup, Sine, SETTLE_CYCLES};
use flapmav_core::vehicle::STATE_FIELDS;
use flapmav_core::{ImpedanceCommand, Record, Stroke, StrokeAverages, Trim, VehicleState, WingCommand, WingSample};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;
use crate::errors::to_py;
use crate::params::{or_default, PyParams};

/// Stroke-averaged forces (N, right wing, body axes) and powers (W) over one periodic cycle.
/// The fields are read as attributes (`lift_N`, `thrust_N`, ...; see `COLUMNS`).
#[pyclass(frozen, module = "flapmav_env._core", name = "StrokeAverages")]
pub struct PyStrokeAverages(StrokeAverages);

conv::record_class!(PyStrokeAverages, StrokeAverages, "StrokeAverages");

/// The hover trim: k_op and the lift peak (MODEL.md §5). The fields are read as attributes
/// (`k_op`, `lift_N`, `k_peak`, `peak_lift_N`; see `COLUMNS`).
#[pyclass(frozen, module = "flapmav_env._core", name = "Trim")]
pub struct PyTrim(Trim);

conv::record_class!(PyTrim, Trim, "Trim");

/// Stroke averages of one wing, body fixed (MODEL.md §5). Angles in rad, k_rot in N*m/rad;
/// psi0 left as None is the neutral 0, and a stroke field left as None takes its nominal
/// value from `params`.
#[pyfunction]
#[pyo3(signature = (krot, psi0 = None, *, bias = None, amplitude = None, omega = None, split = None, params = None))]
#[allow(clippy::too_many_arguments)]
fn stroke_average(
    py: Python<'_>,
    krot: f64,
    psi0: Option<f64>,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
) -> PyResult<PyStrokeAverages> {
    let p = or_default(params);
    let stroke = Stroke::nominal_except(&p, amplitude, omega, split, bias);
    let cmd = WingCommand { impedance: ImpedanceCommand::new(krot, psi0), stroke };
    py.allow_threads(|| flapmav_core::stroke_average(&p, &cmd)).map(PyStrokeAverages).map_err(to_py)
}

/// The cycle that `stroke_average` averages, sample by sample (`p.substeps_per_cycle + 1`
/// samples: the start of each substep and the end): a dict of arrays, one per column of
/// `WING_CYCLE_FIELDS`.
#[pyfunction]
#[pyo3(signature = (krot, psi0 = None, *, bias = None, amplitude = None, omega = None, split = None, params = None))]
#[allow(clippy::too_many_arguments)]
fn wing_cycle<'py>(
    py: Python<'py>,
    krot: f64,
    psi0: Option<f64>,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = or_default(params);
    let stroke = Stroke::nominal_except(&p, amplitude, omega, split, bias);
    let cmd = WingCommand { impedance: ImpedanceCommand::new(krot, psi0), stroke };
    let samples = py.allow_threads(|| flapmav_core::wing_cycle(&p, &cmd)).map_err(to_py)?;
    conv::columns(py, WingSample::COLUMNS, &samples)
}

/// Stroke averages for arrays of k_rot and psi0 (same length), in parallel over `threads`
/// threads (0: all cores) with the GIL released: a dict of arrays, one per field of
/// `StrokeAverages`.
#[pyfunction]
#[pyo3(signature = (krot, psi0, *, bias = None, amplitude = None, omega = None, split = None, params = None, threads = 0))]
#[allow(clippy::too_many_arguments)]
fn stroke_average_batch<'py>(
    py: Python<'py>,
    krot: &Bound<'py, PyArray1<f64>>,
    psi0: &Bound<'py, PyArray1<f64>>,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
    threads: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p = or_default(params);
    let stroke = Stroke::nominal_except(&p, amplitude, omega, split, bias);
    let (krot, psi0) = (conv::readonly("krot", krot)?, conv::readonly("psi0", psi0)?);
    let cmds = WingCommand::grid(krot.as_slice()?, psi0.as_slice()?, stroke).map_err(to_py)?;
    let out = py.allow_threads(|| flapmav_core::stroke_average_batch(&p, &cmds, threads)).map_err(to_py)?;
    conv::columns(py, StrokeAverages::COLUMNS, &out)
}

fn sines(name: &str, rows: Option<&Bound<'_, PyArray2<f64>>>) -> PyResult<Vec<Sine>> {
    let Some(rows) = rows else { return Ok(vec![]) };
    let rows = conv::readonly(name, rows)?;
    let a = rows.as_array();
    if a.ncols() != 3 {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{name} must have 3 columns (amplitude, frequency_hz, phase), got shape {:?}",
            a.shape()
        )));
    }
    Ok(a.rows().into_iter().map(|r| Sine { amplitude: r[0], frequency_hz: r[1], phase: r[2] }).collect())
}

/// One wing's response, body fixed, to impedance commands moved about (krot, psi0) by sums
/// of sines (`flapmav_core::response`): `delta_k` and `psi0_sines` are arrays of rows
/// (amplitude, frequency_hz, phase) for log10(k_rot / krot) and psi0 - psi0; `filter`: through
/// the impedance filter or around it. With `moving` False, a dict of arrays, one per field
/// of `CycleResponse`, one entry per recorded cycle; with `moving` True, the sliding
/// one-cycle averages of `MovingResponse` (time_s, lift_N, thrust_N) at every substep.
/// Stroke fields left as None take their nominal values.
#[pyfunction]
#[pyo3(signature = (krot, psi0 = None, *, cycles, filter, moving, delta_k = None, psi0_sines = None, settle_cycles = None, bias = None, amplitude = None, omega = None, split = None, params = None))]
#[allow(clippy::too_many_arguments)]
fn cycle_response<'py>(
    py: Python<'py>,
    krot: f64,
    psi0: Option<f64>,
    cycles: u32,
    filter: bool,
    moving: bool,
    delta_k: Option<&Bound<'py, PyArray2<f64>>>,
    psi0_sines: Option<&Bound<'py, PyArray2<f64>>>,
    settle_cycles: Option<u32>,
    bias: Option<f64>,
    amplitude: Option<f64>,
    omega: Option<f64>,
    split: Option<f64>,
    params: Option<&PyParams>,
) -> PyResult<Bound<'py, PyDict>> {
    let p = or_default(params);
    let setup = ResponseSetup {
        operating: ImpedanceCommand::new(krot, psi0),
        stroke: Stroke::nominal_except(&p, amplitude, omega, split, bias),
        cycles,
        settle_cycles: settle_cycles.unwrap_or(SETTLE_CYCLES),
        filter,
    };
    let excitation = Excitation { delta_k: sines("delta_k", delta_k)?, psi0: sines("psi0_sines", psi0_sines)? };
    if moving {
        let out: MovingResponse =
            py.allow_threads(|| flapmav_core::response::moving_response(&p, &setup, &excitation)).map_err(to_py)?;
        let dict = PyDict::new(py);
        dict.set_item("time_s", PyArray1::from_vec(py, out.time_s))?;
        dict.set_item("lift_N", PyArray1::from_vec(py, out.lift_N))?;
        dict.set_item("thrust_N", PyArray1::from_vec(py, out.thrust_N))?;
        return Ok(dict);
    }
    let out = py.allow_threads(|| flapmav_core::response::cycle_response(&p, &setup, &excitation)).map_err(to_py)?;
    conv::columns(py, CycleResponse::COLUMNS, &out)
}

/// Solves the hover trim k_op (MODEL.md §5).
#[pyfunction]
#[pyo3(signature = (params = None))]
fn trim(py: Python<'_>, params: Option<&PyParams>) -> PyResult<PyTrim> {
    let p = or_default(params);
    py.allow_threads(|| flapmav_core::trim(&p)).map(PyTrim).map_err(to_py)
}

/// The hovering start state of MODEL.md §7 as a flat array (the layout of `STATE_FIELDS`).
#[pyfunction]
#[pyo3(signature = (params = None))]
fn hover_start<'py>(py: Python<'py>, params: Option<&PyParams>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = or_default(params);
    let s = py.allow_threads(|| VehicleState::hover_start(&p)).map_err(to_py)?;
    Ok(PyArray1::from_slice(py, &s.to_array()))
}

/// Registers this domain's classes and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<PyStrokeAverages>()?;
    m.add_class::<PyTrim>()?;
    m.add_function(wrap_pyfunction!(stroke_average, m)?)?;
    m.add_function(wrap_pyfunction!(stroke_average_batch, m)?)?;
    m.add_function(wrap_pyfunction!(wing_cycle, m)?)?;
    m.add("WING_CYCLE_FIELDS", conv::column_table(m.py(), WingSample::COLUMNS)?)?;
    m.add_function(wrap_pyfunction!(cycle_response, m)?)?;
    m.add("CYCLE_RESPONSE_FIELDS", conv::column_table(m.py(), CycleResponse::COLUMNS)?)?;
    m.add_function(wrap_pyfunction!(trim, m)?)?;
    m.add_function(wrap_pyfunction!(hover_start, m)?)?;
    m.add("STATE_FIELDS", conv::spans(m.py(), &STATE_FIELDS)?)?;
    Ok(())
}
