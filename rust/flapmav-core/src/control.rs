//! The two hand-tuned baseline controllers of the thesis (MODEL.md §6), and their gains.
//!
//! Both run once per stroke cycle, at its start, on the state the vehicle has there (a
//! stroboscopic sample, so the flapping's shaking of the body within the cycle does not
//! reach the feedback), and their output is held over the cycle. They are stateless: what
//! they need of the past (the filtered impedance and bias) is in the vehicle's state, so a
//! saved flight resumes exactly.
//!
//! Forward and lateral are taken along the body's heading (its x axis projected on the
//! horizontal), so that a vehicle that has yawed flies forward where its nose points; in
//! the sagittal maneuvers the heading stays 0 and these are world X and Y.
//!
//! - Force allocation and pitch reference (both; MODEL.md §6, "Pitch reference"): the
//!   force the reference asks the wings for, F = m a_ref + b_v |v_ref| v_ref + m g Z
//!   (§3.3), in the heading's vertical plane. The thrust channel is given the share
//!   `pitch.thrust_share` of its forward part; the body tilt `pitch_ref` is the one at which
//!   the tilted mean lift supplies the rest. Both the lift beyond one body weight and the
//!   thrust are fed forward through the model's slopes at hover (`lift_ff`, `thrust_ff`),
//!   and the LQRs act on what is left. This is a deviation from the thesis's block
//!   diagrams, which print "pitch ref = 0°": its fast forward flight (§6.3.6) says that "the
//!   thrust boost necessary for such velocities is provided through forward pitching of the
//!   body", and a body held level cannot fly that maneuver.
//! - Pitch (both): a PD on the pitch error drives the stroke bias beta_phi, limited, then
//!   low-passed at 10 Hz by the vehicle's bias filter.
//! - MIM: stroke fixed; LQR from the Z error to dK = log10(k_rot / k_op), and from the
//!   forward error to psi0; outputs limited to the control range of §2.4, then low-passed at
//!   10 Hz by the wings' impedance filters.
//! - SCFM: k_rot = k_op, psi0 = 0; lift from omega, thrust from the split delta, limited.
//! - Steering (thesis §6.2.1, MODEL.md §6): when the bearing of the reference deviates from
//!   the heading line by more than `steer.deadband`, MIM sets psi0 of the two wings apart in
//!   proportion to the deviation, to yaw the body, and attenuates |psi0| on the side the body
//!   has rolled to (a smaller |psi0| gives that wing more lift); SCFM sets the split delta of
//!   the two wings apart, the split-cycle literature's yaw control. The lateral position is
//!   not controlled, so both drift sideways while they yaw.
//! - A roll loop for MIM, off by default (not in the thesis): the springs of the two wings
//!   set apart (`steer.mim_roll_dk`) to hold a roll reference that tilts the lift against
//!   the lateral error (`steer.mim_lateral`). It exists because the thesis's correction
//!   cannot hold the roll that yawing makes: at the stroke bias that the pitch trim needs
//!   (about -7 deg at hover), a yaw command rolls the body by some 6 % of the yaw rate, and
//!   with yaw, roll and thrust to serve, two psi0 are one command short.
//!
//! The gains live in `config/flight.toml`; the LQR gains, the feed-forward slopes and the
//! SCFM yaw gain are written there by `training/design_gains.py`.
//!
//! The module is split by concern, one file each under `control/`: `config.rs` (the flight
//! config: gains and limits), `input.rs` (what a controller sees, [`ControlInput`], and the
//! [`Controller`] trait), `actuation.rs` (what a controller commands, [`Actuation`]),
//! `allocation.rs` (what both baselines compute alike: the force allocation and pitch
//! reference, the pitch PD, the steering deviation), `mim.rs` and `scfm.rs` (the two
//! controllers) and `registry.rs` (the controller registry, [`CONTROLLERS`]: one row per
//! controller, with its name, actuation, constructor, gain sections and doc, and the lookups
//! [`baseline`] and [`baseline_trimmed`]). Everything public is re-exported here, so every
//! path is `control::X`.
//!
//! Adding a controller is one row of [`CONTROLLERS`] plus its constructor: a type that
//! implements [`Controller`], in a file of its own under `control/`, with its gains in a
//! section of [`FlightConfig`] (and `config/flight.toml`). The flights, the environments'
//! `baseline_actions` and Python's `CONTROLLERS` and `CONTROLLER_TABLE` take it from the row.

mod actuation;
mod allocation;
mod config;
mod input;
mod mim;
mod registry;
mod scfm;
#[cfg(test)]
mod tests;

pub use actuation::Actuation;
pub use allocation::Allocation;
pub use config::{FlightConfig, FlightLimits, MimGains, PitchGains, ScfmGains, SteerGains, DEFAULT_FLIGHT_TOML};
pub use input::{heading_pitch_roll, ControlInput, Controller};
pub use mim::Mim;
pub use registry::{baseline, baseline_trimmed, ControllerSpec, CONTROLLERS, CONTROLLER_NAMES};
pub use scfm::Scfm;
