//! # flapmav-core
//!
//! The physics of a hummingbird-scale, two-winged flapping-wing micro air vehicle whose
//! wings pitch passively on a tunable torsional spring, after H. Mahjoubi, *Passive
//! Dynamics and Maneuverability in Flapping-Wing Robots* (UC Santa Barbara, 2013). The
//! specification is `MODEL.md` (shipped beside the repository as `shared/MODEL.md`); every
//! equation in this crate cites its section.
//!
//! - Units are SI; angles are radians. A name carries its unit where it is not SI radians.
//! - Body frame: x forward, y left, z up (§3.1). Forces of one wing are reported for the
//!   right wing, with the lateral force positive outward (§2.3).
//! - Stroke angle phi, positive toward the front; pitch psi from the vertical, positive
//!   when the trailing edge swings toward the direction of positive phi_dot (§2.2).
//!
//! The modules, from the wing up: [`params`] (the one config), [`stroke`], [`aero`],
//! [`wing`], [`energy`], [`average`] and [`mod@trim`] (one wing, body fixed); [`vehicle`] (the
//! 6-DoF body with both wings), [`control`] (the MIM and SCFM baselines), [`maneuver`]
//! (references) and [`flight`]; [`mod@env`] (N vehicles as RL environments); [`machine`]
//! (the CPU's measured ceiling, for the throughput benchmark).
//!
//! This crate knows nothing of Python; `flapmav-py` wraps it.
//!
//! ```
//! use flapmav_core::{stroke_average, trim, ImpedanceCommand, Params, WingCommand};
//! let p = Params::default();
//! let k_op = trim(&p).unwrap().k_op;
//! let cmd = WingCommand { impedance: ImpedanceCommand { krot: k_op, psi0: 0.0 }, stroke: p.nominal_stroke() };
//! let avg = stroke_average(&p, &cmd).unwrap();
//! assert!((avg.lift / p.weight() - 0.5).abs() < 1e-6);
//! ```

pub mod aero;
pub mod average;
pub mod control;
pub mod energy;
pub mod env;
pub mod error;
pub mod flight;
pub mod integrate;
pub mod machine;
pub mod maneuver;
pub mod params;
pub mod stroke;
pub mod trim;
pub mod vehicle;
pub mod wing;

pub use average::{stroke_average, stroke_average_batch, StrokeAverages, WingCommand};
pub use error::Error;
pub use params::{Airflow, FieldInfo, Params, Range, FIELDS};
pub use stroke::{CycleGrid, Half, Stroke, StrokeKinematics};
pub use trim::{trim, Trim};
pub use vehicle::{step_cycle, CycleCommand, Disturbance, Energy, VehicleState};
pub use wing::{ImpedanceCommand, WingState};

/// The number of threads to use for a request of `requested` (0: all cores). The core
/// count is read once: asking the system costs file reads (cgroup limits) on every call.
pub(crate) fn thread_count(requested: usize) -> usize {
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    match requested {
        0 => *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |t| t.get())),
        t => t,
    }
}
