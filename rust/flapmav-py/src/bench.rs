//! The throughput benchmark's Rust side: the core's batch stepper timed in Rust, the CPU's
//! measured ceiling, and the hand count of the kernel's work.

use flapmav_core::error::check_field;
use flapmav_core::simd::Build;
use flapmav_core::vehicle::{Stepper, EXP_PER_SUBSTEP, FLOP_PER_SUBSTEP, SIN_COS_PER_SUBSTEP};
use flapmav_core::{CycleCommand, Range, VehicleState};
use numpy::PyArray2;
use pyo3::prelude::*;

use crate::errors::to_py;
use crate::params::{or_default, PyParams};

/// Steps every row of `states` (n x len(STATE_FIELDS), in place) by `cycles` stroke cycles
/// of one fixed command, with the GIL released, over `threads` threads (0: all cores), by
/// the lane stepper (with `plain`, by the plain one). Returns the wall time of the stepping
/// alone (s), measured in Rust.
#[pyfunction]
#[pyo3(signature = (states, *, krot, psi0, omega, split, bias, cycles, threads, params, plain))]
#[allow(clippy::too_many_arguments)]
fn time_step_batch(
    py: Python<'_>,
    states: &Bound<'_, PyArray2<f64>>,
    krot: f64,
    psi0: f64,
    omega: f64,
    split: f64,
    bias: f64,
    cycles: u32,
    threads: usize,
    params: Option<&PyParams>,
    plain: bool,
) -> PyResult<f64> {
    let p = or_default(params);
    let stepper = if plain { Stepper::Plain } else { Stepper::Lanes };
    let mut states = crate::conv::readwrite("states", states)?;
    let flat = states.as_slice_mut()?;
    let mut vehicles = VehicleState::from_rows(flat).map_err(to_py)?;
    let cmd = CycleCommand::symmetric(krot, psi0, omega, split, bias);
    let elapsed = py
        .allow_threads(|| flapmav_bench::time_step_batch(&p, &mut vehicles, &cmd, cycles, threads, stepper))
        .map_err(to_py)?;
    VehicleState::to_rows(&vehicles, flat);
    Ok(elapsed)
}

/// The measured peak double-precision rate of this CPU (GFLOP/s) on `threads` threads (0:
/// all cores), from a kernel of fused multiply-adds run for about `seconds`.
/// The most threads `peak_gflops` probes (0: all cores).
const MAX_PROBE_THREADS: usize = 4096;

#[pyfunction]
#[pyo3(signature = (threads, seconds))]
fn peak_gflops(py: Python<'_>, threads: usize, seconds: f64) -> PyResult<f64> {
    check_field("seconds", seconds, Range::Positive, "s").map_err(to_py)?;
    // One probe per thread, each a part of the pool's work list: a huge count (2**40) grew
    // that list until the process was killed for its memory.
    check_field("threads", threads as f64, Range::Closed(0.0, MAX_PROBE_THREADS as f64), "1").map_err(to_py)?;
    Ok(py.allow_threads(|| flapmav_bench::peak_gflops(threads, seconds)))
}

/// The build of the vectorised kernels that this CPU runs: "avx512", "avx2" or "portable".
#[pyfunction]
fn instruction_set() -> &'static str {
    Build::detect().name()
}

/// Registers this domain's functions and constants.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(time_step_batch, m)?)?;
    m.add_function(wrap_pyfunction!(peak_gflops, m)?)?;
    m.add_function(wrap_pyfunction!(instruction_set, m)?)?;
    m.add("FLOP_PER_SUBSTEP", FLOP_PER_SUBSTEP)?;
    m.add("SIN_COS_PER_SUBSTEP", SIN_COS_PER_SUBSTEP)?;
    m.add("EXP_PER_SUBSTEP", EXP_PER_SUBSTEP)?;
    Ok(())
}
