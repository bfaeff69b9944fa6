//! The controller registry: one row per baseline controller ([`CONTROLLERS`]), as a flight,
//! the environments and Python choose them: [`baseline`], and [`baseline_trimmed`] for a
//! vehicle whose k_op is known.
//!
//! A row holds the controller's name, the actuation it flies through an environment, its
//! constructor, the sections of the flight config that hold its gains and a one-line doc.
//! Adding a controller is one row here plus its constructor: a type implementing
//! [`Controller`] in a file of its own under `control/` (as `mim.rs` and `scfm.rs` are), its
//! gains a section of [`FlightConfig`]. Nothing else names a controller.

use super::actuation::Actuation;
use super::config::FlightConfig;
use super::input::Controller;
use super::mim::Mim;
use super::scfm::Scfm;
use crate::error::Error;
use crate::params::Params;
use crate::trim::trim;

/// One baseline controller: a row of [`CONTROLLERS`].
#[derive(Clone, Copy, Debug)]
pub struct ControllerSpec {
    /// Its name, as flights, tables and Python name it (and its [`Controller::name`]).
    pub name: &'static str,
    /// What it commands, and so the actuation of an environment it flies.
    pub actuation: Actuation,
    /// The controller for the vehicle `p` trimmed at `k_op` (N*m/rad), with the gains of the
    /// flight config.
    pub build: fn(p: &Params, gains: &FlightConfig, k_op: f64) -> Box<dyn Controller>,
    /// The sections of the flight config ([`FlightConfig`]) it reads its gains from.
    pub gains: &'static [&'static str],
    /// What it is, in a line.
    pub doc: &'static str,
}

/// Every baseline controller: the one table.
pub const CONTROLLERS: &[ControllerSpec] = &[
    ControllerSpec {
        name: "mim",
        actuation: Actuation::Impedance,
        build: |p, gains, k_op| Box::new(Mim::trimmed(p, gains, k_op)),
        gains: &["pitch", "steer", "mim"],
        doc: "Mechanical impedance manipulation (MODEL.md §6): the stroke held, lift through k_rot, thrust through psi0.",
    },
    ControllerSpec {
        name: "scfm",
        actuation: Actuation::Scfm,
        build: |p, gains, k_op| Box::new(Scfm::trimmed(p, gains, k_op)),
        gains: &["pitch", "steer", "scfm"],
        doc: "Split-cycle constant-period frequency modulation (MODEL.md §6): k_rot = k_op, lift through omega, thrust through the split.",
    },
];

/// The names of every controller, in the order of [`CONTROLLERS`] (the allowed values of a
/// setting that names one, such as an environment's `residual`).
pub const CONTROLLER_NAMES: [&str; CONTROLLERS.len()] = {
    let mut names = [""; CONTROLLERS.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = CONTROLLERS[i].name;
        i += 1;
    }
    names
};

impl ControllerSpec {
    /// The row of the controller `name`: "mim" or "scfm".
    pub fn named(name: &str) -> Result<&'static ControllerSpec, Error> {
        CONTROLLERS.iter().find(|c| c.name == name).ok_or_else(|| {
            let names: Vec<String> = CONTROLLERS.iter().map(|c| format!("{:?}", c.name)).collect();
            Error::Invalid(format!("controller {name:?} is not one of {}", names.join(", ")))
        })
    }
}

/// A baseline controller by name: "mim" or "scfm".
pub fn baseline(name: &str, p: &Params, gains: &FlightConfig) -> Result<Box<dyn Controller>, Error> {
    baseline_trimmed(name, p, gains, trim(p)?.k_op)
}

/// [`baseline`] for a vehicle whose k_op is known already.
pub fn baseline_trimmed(name: &str, p: &Params, gains: &FlightConfig, k_op: f64) -> Result<Box<dyn Controller>, Error> {
    ControllerSpec::named(name).map(|c| (c.build)(p, gains, k_op))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_builds_its_controller_and_names_real_gain_sections() {
        let (p, gains) = (Params::default(), FlightConfig::default());
        let k_op = trim(&p).unwrap().k_op;
        let sections = match serde_json::to_value(&gains).unwrap() {
            serde_json::Value::Object(m) => m,
            _ => unreachable!(),
        };
        let mut names: Vec<&str> = CONTROLLERS.iter().map(|c| c.name).collect();
        for c in CONTROLLERS {
            let built = baseline_trimmed(c.name, &p, &gains, k_op).unwrap();
            assert_eq!((built.name(), built.k_op()), (c.name, k_op));
            assert_eq!(baseline(c.name, &p, &gains).unwrap().name(), c.name);
            assert!(c.gains.iter().all(|s| sections.contains_key(*s)), "{}: {:?}", c.name, c.gains);
            assert!(!c.doc.is_empty() && !c.doc.contains('\n'), "{}", c.name);
        }
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), CONTROLLERS.len(), "a controller name twice");
        let e = baseline("pid", &p, &gains).err().unwrap().to_string();
        assert!(e.starts_with("controller \"pid\" is not one of \"mim\", \"scfm\""), "{e}");
    }
}
