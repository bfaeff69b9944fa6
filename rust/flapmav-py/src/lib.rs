//! `flapmav_env._core`: the thin PyO3 layer over `flapmav-core`.
//!
//! One file per domain of the core (tokenizers' layout): `params`, `physics` (one wing, the
//! trim, the vehicle state), `flight`, `env` (the RL batch), `study` (the studies' setups)
//! and `bench` (the throughput benchmark's Rust side); `conv` converts values generically
//! from the core's tables and `errors` is the one place where errors become exceptions.
//! Each function borrows its arguments, calls the core (with the GIL released where the
//! work is large) and converts the result. No physics, schema, default or rename lives
//! here: every name, unit and default comes from the core.

mod bench;
mod conv;
mod env;
mod errors;
mod flight;
mod params;
mod physics;
mod study;

use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    physics::register(m)?;
    flight::register(m)?;
    env::register(m)?;
    study::register(m)?;
    bench::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
