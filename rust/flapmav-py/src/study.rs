//! The studies' setups, `SysidSetup` and `CouplingSetup`, with the core's field tables
//! (`flapmav_core::study`). Both classes can be subclassed: `flapmav_env.study.sysid` and
//! `flapmav_env.study.coupling` add the studies' methods to them in Python.

use flapmav_core::study::{CouplingSetup, SysidSetup};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conv;

/// The setup of the system identification around hover (thesis §5.3.1), with the core's
/// field table (`SysidSetup.fields()`).
///
/// `SysidSetup(**settings)` starts from the defaults; an unknown key, a wrong type or a
/// value out of range is refused by name.
#[pyclass(frozen, subclass, module = "flapmav_env._core", name = "SysidSetup")]
#[derive(Clone)]
pub struct PySysidSetup(pub SysidSetup);

conv::table_class!(PySysidSetup, SysidSetup, "SysidSetup", {});

/// The setup of the decoupling study around hover (thesis §5.3.2), with the core's field
/// table (`CouplingSetup.fields()`).
///
/// `CouplingSetup(**settings)` starts from the defaults; an unknown key, a wrong type or a
/// value out of range is refused by name.
#[pyclass(frozen, subclass, module = "flapmav_env._core", name = "CouplingSetup")]
#[derive(Clone)]
pub struct PyCouplingSetup(pub CouplingSetup);

conv::table_class!(PyCouplingSetup, CouplingSetup, "CouplingSetup", {});

/// Registers this domain's classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySysidSetup>()?;
    m.add_class::<PyCouplingSetup>()?;
    Ok(())
}
