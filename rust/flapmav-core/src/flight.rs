//! Flying a maneuver with a controller (MODEL.md §6, §7), and what it cost (§4).
//!
//! The flight advances one stroke cycle at a time: at the start of each cycle the
//! controller sees the state and the reference, and its command is held over the cycle.
//! A flight that tumbles, leaves the flight box or produces a non-finite state has lost
//! control: it ends there, `lost_control` says why, and its summary covers only the finite
//! part, so no NaN reaches a table.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::control::{Controller, FlightLimits};
use crate::error::Error;
use crate::maneuver::Maneuver;
use crate::params::Params;
use crate::vehicle::{step_cycle, CycleCommand, Disturbance, VehicleState};

/// The vehicle at the start of one cycle, and the command it got for that cycle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The state at the start of the cycle.
    pub state: VehicleState,
    /// The reference position there (m).
    pub reference: Vector3<f64>,
    /// The command for the cycle.
    pub command: CycleCommand,
}

/// Why a flight ended early.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LostControl {
    /// When (s).
    pub time: f64,
    /// What happened, in words.
    pub reason: String,
}

/// The figures of one flight (§7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Energy spent, E_IM = E_stroke + impedance term (§4) (J).
    pub energy: f64,
    /// The stroke part of it, E_stroke (J).
    pub energy_stroke: f64,
    /// energy / duration (W).
    pub mean_power: f64,
    /// Time flown (s).
    pub duration: f64,
    /// RMS distance to the reference over the cycle starts (m).
    pub rms_error: f64,
    /// Largest distance to the reference at a cycle start (m).
    pub max_error: f64,
    /// Speed at the end (m/s), averaged over the last cycle.
    pub final_speed: f64,
    /// Set when the flight lost control.
    pub lost_control: Option<LostControl>,
}

/// A whole flight: its samples (if recorded), its last state and its summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightLog {
    /// One sample per cycle, if recording was asked for.
    pub samples: Vec<Sample>,
    /// The state at the end.
    pub last: VehicleState,
    /// The summary.
    pub summary: Summary,
}

/// Whether `state` is still under control.
fn check(limits: &FlightLimits, s: &VehicleState) -> Option<String> {
    if !s.is_finite() {
        return Some("the state is no longer finite".to_owned());
    }
    let tilt = s.tilt();
    if tilt > limits.max_tilt {
        return Some(format!("tumbled: tilt {:.1} deg > {:.1} deg", tilt.to_degrees(), limits.max_tilt.to_degrees()));
    }
    let p = s.position;
    if (0..3).any(|i| p[i] < limits.box_min[i] || p[i] > limits.box_max[i]) {
        return Some(format!("left the flight box at ({:.2}, {:.2}, {:.2}) m", p.x, p.y, p.z));
    }
    None
}

/// Flies `maneuver` with `controller` from `start` until `until` (s of flight time),
/// recording a sample per cycle if `record`. `disturbance` acts on every cycle.
/// Resuming a saved state gives exactly the flight that was not interrupted.
#[allow(clippy::too_many_arguments)]
pub fn fly_from(
    p: &Params,
    controller: &dyn Controller,
    maneuver: &Maneuver,
    limits: &FlightLimits,
    start: VehicleState,
    until: f64,
    disturbance: &Disturbance,
    record: bool,
) -> Result<FlightLog, Error> {
    p.validate()?;
    if !until.is_finite() {
        return Err(Error::Invalid(format!("duration = {until} s must be finite")));
    }
    let t0 = start.time;
    let e0 = start.energy;
    let mut state = start;
    let mut samples = Vec::new();
    let (mut sum_sq, mut max_err, mut n) = (0.0, 0.0f64, 0usize);
    let mut lost = None;
    // Half a step of slack so that rounding in the accumulated time does not add a cycle.
    let slack = 0.5 * 2.0 * std::f64::consts::PI / p.stroke_omega * 1e-6;
    loop {
        let r = maneuver.reference(state.time);
        let err = (state.position - r.position).norm();
        sum_sq += err * err;
        max_err = max_err.max(err);
        n += 1;
        if state.time >= until - slack {
            break;
        }
        let command = controller.command(&state, &r);
        if record {
            samples.push(Sample { state: state.clone(), reference: r.position, command });
        }
        let mut next = state.clone();
        step_cycle(p, &mut next, &command, disturbance)?;
        if let Some(reason) = check(limits, &next) {
            lost = Some(LostControl { time: next.time, reason });
            if next.is_finite() {
                state = next;
            }
            break;
        }
        state = next;
    }
    let duration = state.time - t0;
    let energy = state.energy.total() - e0.total();
    let summary = Summary {
        energy,
        energy_stroke: state.energy.stroke - e0.stroke,
        mean_power: if duration > 0.0 { energy / duration } else { 0.0 },
        duration,
        rms_error: (sum_sq / n as f64).sqrt(),
        max_error: max_err,
        final_speed: state.mean_velocity.norm(),
        lost_control: lost,
    };
    Ok(FlightLog { samples, last: state, summary })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{baseline, FlightConfig};
    use crate::trim::trim;

    fn start(p: &Params) -> VehicleState {
        VehicleState::hovering(p, trim(p).unwrap().k_op).unwrap()
    }

    #[test]
    fn hover_holds_position_within_millimetres_under_both_controllers() {
        let p = Params::default();
        let cfg = FlightConfig::default();
        let m = Maneuver::builtin("hover").unwrap();
        for name in ["mim", "scfm"] {
            let c = baseline(name, &p, &cfg).unwrap();
            let log =
                fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 4.0, &Disturbance::default(), false).unwrap();
            assert!(log.summary.lost_control.is_none(), "{name}");
            assert!(log.summary.max_error < 5e-3, "{name}: {:?}", log.summary);
            assert!(log.summary.energy > 0.0);
        }
    }

    #[test]
    fn a_run_saved_mid_way_and_resumed_matches_exactly_and_energy_adds_up() {
        let p = Params::default();
        let cfg = FlightConfig::default();
        let m = Maneuver::builtin("square").unwrap();
        for name in ["mim", "scfm"] {
            let c = baseline(name, &p, &cfg).unwrap();
            let d = Disturbance::default();
            let whole = fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 3.0, &d, false).unwrap();
            let first = fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 1.2, &d, false).unwrap();
            let saved = serde_json::to_string(&first.last).unwrap();
            let resumed: VehicleState = serde_json::from_str(&saved).unwrap();
            let second = fly_from(&p, c.as_ref(), &m, &cfg.limits, resumed, 3.0, &d, false).unwrap();
            assert_eq!(second.last, whole.last, "{name}");
            assert!(first.summary.energy > 0.0 && second.summary.energy > 0.0);
            let sum = first.summary.energy + second.summary.energy;
            assert!((sum - whole.summary.energy).abs() <= 1e-12 * whole.summary.energy, "{name}");
        }
    }

    #[test]
    fn leaving_the_box_is_lost_control_not_a_crash() {
        let p = Params::default();
        let mut cfg = FlightConfig::default();
        cfg.limits.box_max[0] = 0.3;
        let c = baseline("mim", &p, &cfg).unwrap();
        let m = Maneuver::builtin("forward").unwrap();
        let log = fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 15.0, &Disturbance::default(), true).unwrap();
        let lost = log.summary.lost_control.expect("left the box");
        assert!(lost.reason.contains("flight box"), "{lost:?}");
        assert!(log.summary.duration < 15.0 && log.summary.energy.is_finite());
    }

    #[test]
    fn a_violent_disturbance_tumbles_the_vehicle() {
        let p = Params::default();
        let cfg = FlightConfig::default();
        let c = baseline("scfm", &p, &cfg).unwrap();
        let m = Maneuver::builtin("hover").unwrap();
        let kick = Disturbance { torque: Vector3::new(2e-3, 0.0, 0.0), ..Disturbance::default() };
        let log = fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 2.0, &kick, false).unwrap();
        let lost = log.summary.lost_control.expect("tumbled");
        assert!(lost.reason.contains("tumbled"), "{lost:?}");
        assert!(log.summary.rms_error.is_finite());
    }
}
