//! # flapmav-core
//!
//! The physics of a hummingbird-scale, two-winged flapping-wing micro air vehicle whose
//! wings pitch passively on a tunable torsional spring, after H. Mahjoubi, *Passive
//! Dynamics and Maneuverability in Flapping-Wing Robots* (UC Santa Barbara, 2013). The
//! model is the repository's `docs/MODEL.md` (cited as `MODEL.md §N`); every
//! equation in this crate cites its section.
//!
//! - Units are SI; angles are radians. A name carries its unit where it is not SI radians.
//! - Body frame: x forward, y left, z up (§3.1). Forces of one wing are reported for the
//!   right wing, with the lateral force positive outward (§2.3).
//! - Stroke angle phi, positive toward the front; pitch psi from the vertical, positive
//!   when the trailing edge swings toward the direction of positive phi_dot (§2.2).
//!
//! - Names: every quantity the crate reports (stroke averages, trims, step infos, flight
//!   summaries, history columns, state and observation spans) and every setting of an
//!   environment carries its SI unit as a suffix (`lift_N`, `energy_J`, `time_s`,
//!   `position_scale_m`, `velocity_error_mps`); angles (rad), angular rates (rad/s),
//!   stiffnesses (N*m/rad) and pure numbers carry none. The model's parameter table
//!   ([`Params`]) keeps the thesis's symbols (`rho`, `m_body`, `j_psi`), with their units in
//!   the table. A unit that is not SI is always named (`impedance_filter_hz`). Python uses the
//!   same names: nothing is renamed at the boundary.
//!
//! The modules, from the wing up: [`error`] (the validation vocabulary, a leaf) and
//! [`fields`] (field tables and layouts); [`params`] (the one config), [`stroke`], [`aero`],
//! [`wing`], [`energy`], [`average`], [`mod@trim`] and [`response`] (one wing, body fixed:
//! held commands, and commands that change in time); [`study`] (the setups of the two
//! studies that drive [`response`], thesis §5.3); [`vehicle`] (the
//! 6-DoF body with both wings, and its lane kernel, built for the instruction set that
//! [`simd`] detects), [`control`] (the MIM and SCFM baselines), [`maneuver`] (references:
//! segments and waypoints), [`task`] (the built-in maneuvers and the tasks) and [`flight`];
//! [`mod@env`] (N vehicles as RL environments); [`parallel`] (the one thread fan-out that
//! every batch uses).
//!
//! - Registries: what a user picks by name is one row of one table, and every list, allowed
//!   value, lookup and message that names it derives from that table.
//!   [`task::TASKS`] holds the tasks (name, built-in maneuver, duration, doc, reference);
//!   [`control::CONTROLLERS`] the baseline controllers (name, actuation, constructor, gain
//!   sections, doc); [`env::REWARD_TERMS`] the reward's terms (name, settings, formula).
//!   A new task is one row of `TASKS` and its reference function, in `task.rs`; a new
//!   controller one row of `CONTROLLERS` (`control/registry.rs`) and its constructor, a
//!   [`control::Controller`] in a file of its own under `control/`. Python reads the same
//!   tables (`TASK_TABLE`, `CONTROLLER_TABLE`, `REWARD_TERMS`).
//!
//! This crate knows nothing of Python; `flapmav-py` wraps it.
//!
//! ```
//! use flapmav_core::{stroke_average, trim, ImpedanceCommand, Params, Stroke, WingCommand};
//! let p = Params::default();
//! let k_op = trim(&p).unwrap().k_op;
//! let cmd = WingCommand { impedance: ImpedanceCommand { krot: k_op, psi0: 0.0 }, stroke: Stroke::nominal(&p) };
//! let avg = stroke_average(&p, &cmd).unwrap();
//! assert!((avg.lift_N / p.weight_N() - 0.5).abs() < 1e-6);
//! ```

pub mod aero;
pub mod average;
pub mod control;
pub mod energy;
pub mod env;
pub mod error;
pub mod fields;
pub mod flight;
pub mod integrate;
pub mod maneuver;
pub mod parallel;
pub mod params;
pub mod response;
pub mod simd;
pub mod stroke;
pub mod study;
pub mod task;
pub mod trim;
pub mod vehicle;
pub mod wing;

pub use average::{stroke_average, stroke_average_batch, wing_cycle, StrokeAverages, WingCommand, WingSample};
pub use error::{Error, Range};
pub use fields::{Column, FieldInfo, Record, Setting, Span, Table};
pub use params::{Airflow, Params, FIELDS};
pub use stroke::{CycleGrid, Half, HalfStroke, Stroke, StrokeKinematics};
pub use trim::{trim, Trim};
pub use vehicle::{step_cycle, CycleCommand, Disturbance, Energy, VehicleState};
pub use wing::{ImpedanceCommand, WingState};
