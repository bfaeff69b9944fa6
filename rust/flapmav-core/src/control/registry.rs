//! The baseline controllers by name ([`BASELINES`]), as a flight, the environments and
//! Python choose them: [`baseline`], and [`baseline_trimmed`] for a vehicle whose k_op is
//! known.

use super::config::FlightConfig;
use super::input::Controller;
use super::mim::Mim;
use super::scfm::Scfm;
use crate::error::Error;
use crate::params::Params;
use crate::trim::trim;

/// The names of the baseline controllers.
pub const BASELINES: [&str; 2] = ["mim", "scfm"];

/// A baseline controller by name: "mim" or "scfm".
pub fn baseline(name: &str, p: &Params, gains: &FlightConfig) -> Result<Box<dyn Controller>, Error> {
    baseline_trimmed(name, p, gains, trim(p)?.k_op)
}

/// [`baseline`] for a vehicle whose k_op is known already.
pub fn baseline_trimmed(name: &str, p: &Params, gains: &FlightConfig, k_op: f64) -> Result<Box<dyn Controller>, Error> {
    match name {
        "mim" => Ok(Box::new(Mim::trimmed(p, gains, k_op))),
        "scfm" => Ok(Box::new(Scfm::trimmed(p, gains, k_op))),
        other => Err(Error::Invalid(format!(
            "controller {other:?} is not one of {}",
            BASELINES.map(|b| format!("{b:?}")).join(", ")
        ))),
    }
}
