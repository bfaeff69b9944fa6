//! Flying a maneuver with a controller (MODEL.md §6, §7), and what it cost (§4).
//!
//! The flight advances one stroke cycle at a time: at the start of each cycle the
//! controller sees the state and the reference, and its command is held over the cycle.
//! A flight that tumbles, leaves the flight box (which moves with the reference) or
//! produces a non-finite state has lost control: it ends there, `lost_control` says why,
//! and its summary covers only the finite part, so no NaN reaches a table. Otherwise it
//! ends exactly on its duration, the last stroke cycle cut short where needed.
//!
//! A recorded flight's history has the columns of [`LOG_COLUMNS`].
//!
//! Beside its energy a flight reports E_psi (§4), what active pitch actuators in place of
//! the springs would spend on the same pitch profiles, the comparison of the thesis's §6.4.
//! It is computed cycle by cycle ([`crate::vehicle::pitch_energy`], with its other readings: [`pitch_readings`]), off the path the environments step.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::control::{baseline, Controller, FlightConfig, FlightLimits};
use crate::energy::PitchReadings;
use crate::error::{check_field, Error, Range};
use crate::fields::{Column, Record, Table};
use crate::maneuver::Maneuver;
use crate::params::Params;
use crate::vehicle::{
    pitch_readings, step_cycle, step_part_of_cycle, CycleCommand, CyclePart, Disturbance, VehicleState,
};

/// The vehicle at the start of one cycle, and the command it got for that cycle. Its
/// columns ([`LOG_COLUMNS`]) are a flight's history.
#[allow(non_snake_case)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The state at the start of the cycle.
    pub state: VehicleState,
    /// The reference position there (m).
    pub reference: Vector3<f64>,
    /// The command for the cycle.
    pub command: CycleCommand,
    /// E_psi from the start of the flight to this sample (J), §4: not part of the state's
    /// energy ([`pitch_energy`]).
    pub energy_pitch_J: f64,
}

/// The figures of one flight (§7). The names carry their units, as every reported quantity
/// does (crate docs).
#[allow(non_snake_case)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Energy spent, E_IM = E_stroke + impedance term (§4) (J).
    pub energy_J: f64,
    /// The stroke part of it, E_stroke (J).
    pub energy_stroke_J: f64,
    /// E_psi (J), §4: what active pitch actuators would spend to move the wings through the
    /// same pitch profiles without their springs (thesis §6.4); not part of `energy_J`.
    pub energy_pitch_J: f64,
    /// Every reading of the active-pitch energy over the flight (§4; `spring_J` is
    /// `energy_pitch_J`): the analysis of the thesis's eq. 6.13 compares them.
    pub pitch_readings: PitchReadings,
    /// energy / duration (W).
    pub mean_power_W: f64,
    /// Time flown (s): the duration asked for, to rounding, unless control was lost.
    pub duration_s: f64,
    /// RMS distance to the reference over the cycle starts (the controllers' samples), and
    /// where control was lost (m).
    pub rms_error_m: f64,
    /// Largest distance to the reference at those instants (m).
    pub max_error_m: f64,
    /// Speed at the end (m/s), averaged over the last whole cycle.
    pub final_speed_mps: f64,
    /// Whether the flight lost control (and ended there).
    pub lost_control: bool,
    /// What happened, in words, when it did.
    pub lost_control_reason: Option<String>,
    /// When it did (s).
    pub lost_control_time_s: Option<f64>,
}

/// A whole flight: its samples (if recorded), its last cycle start, its end and its summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightLog {
    /// One sample per cycle, if recording was asked for.
    pub samples: Vec<Sample>,
    /// The state at the last cycle start at or before the end: a flight resumed from it
    /// continues exactly the flight that was not interrupted.
    pub last: VehicleState,
    /// The state at the end: on the duration, or where control was lost. When the
    /// duration falls inside a cycle this is part of the way through that cycle (see
    /// [`step_part_of_cycle`]), and a flight must not resume from it.
    pub end: VehicleState,
    /// The summary, from the start to `end`.
    pub summary: Summary,
}

/// Why `state` is no longer under control, if it is not: a non-finite state, a tilt past
/// the limit, or the flight box around the reference position `reference` left.
fn check(limits: &FlightLimits, s: &VehicleState, reference: &Vector3<f64>) -> Option<String> {
    if !s.is_finite() {
        return Some("the state is no longer finite".to_owned());
    }
    let tilt = s.tilt();
    if tilt > limits.max_tilt {
        return Some(format!("tumbled: tilt {:.1} deg > {:.1} deg", tilt.to_degrees(), limits.max_tilt.to_degrees()));
    }
    if limits.outside(&s.position, reference) {
        let (p, e) = (s.position, s.position - reference);
        return Some(format!(
            "left the flight box at ({:.2}, {:.2}, {:.2}) m, ({:.2}, {:.2}, {:.2}) m from the reference",
            p.x, p.y, p.z, e.x, e.y, e.z
        ));
    }
    None
}

/// Flies `maneuver` with `controller` from `start` for exactly `until - start.time` s of
/// flight time (the last cycle cut short where the duration falls inside it, so that every
/// flight of a table covers the same simulated time), recording a sample per cycle if
/// `record`. `disturbance` acts on every cycle. Resuming from `last` gives exactly the
/// flight that was not interrupted.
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
    let mut end = None;
    let mut samples = Vec::new();
    let (mut sum_sq, mut max_err, mut n) = (0.0, 0.0f64, 0usize);
    let mut track = |s: &VehicleState| {
        let err = (s.position - maneuver.reference(s.time).position).norm();
        sum_sq += err * err;
        max_err = max_err.max(err);
        n += 1;
    };
    let mut lost: Option<(String, f64)> = None;
    // The active-pitch readings (E_psi their first) up to `state`, and up to `end` once the
    // flight ends.
    let (mut e_pitch, mut e_pitch_end) = (PitchReadings::default(), None);
    loop {
        track(&state);
        let r = maneuver.reference(state.time);
        let command = controller.command(&state, &r);
        let part = CyclePart::until(p, &command, state.time, until);
        if part == CyclePart::Done {
            break;
        }
        if record {
            samples.push(Sample {
                state: state.clone(),
                reference: r.position,
                command,
                energy_pitch_J: e_pitch.spring_J,
            });
        }
        let mut next = state.clone();
        let fraction = match part {
            CyclePart::Part(fraction) => {
                step_part_of_cycle(p, &mut next, &command, disturbance, fraction)?;
                fraction
            }
            _ => {
                step_cycle(p, &mut next, &command, disturbance)?;
                1.0
            }
        };
        let e_next = e_pitch.add(&pitch_readings(p, &state, &command, disturbance, fraction)?);
        if let Some(reason) = check(limits, &next, &maneuver.reference(next.time).position) {
            lost = Some((reason, next.time));
            if next.is_finite() {
                track(&next);
                end = Some(next);
                e_pitch_end = Some(e_next);
            }
            break;
        }
        if matches!(part, CyclePart::Part(_)) {
            end = Some(next);
            e_pitch_end = Some(e_next);
            break;
        }
        state = next;
        e_pitch = e_next;
    }
    let end = end.unwrap_or_else(|| state.clone());
    let duration = end.time - t0;
    let energy = end.energy.total() - e0.total();
    let summary = Summary {
        energy_J: energy,
        energy_stroke_J: end.energy.stroke - e0.stroke,
        energy_pitch_J: e_pitch_end.unwrap_or(e_pitch).spring_J,
        pitch_readings: e_pitch_end.unwrap_or(e_pitch),
        mean_power_W: if duration > 0.0 { energy / duration } else { 0.0 },
        duration_s: duration,
        rms_error_m: (sum_sq / n as f64).sqrt(),
        max_error_m: max_err,
        final_speed_mps: state.mean_velocity.norm(),
        lost_control: lost.is_some(),
        lost_control_time_s: lost.as_ref().map(|l| l.1),
        lost_control_reason: lost.map(|l| l.0),
    };
    Ok(FlightLog { samples, last: state, end, summary })
}

const fn col(name: &'static str, unit: &'static str, doc: &'static str, get: fn(&Sample) -> f64) -> Column<Sample> {
    Column::new(name, unit, doc, get)
}

/// The columns of a flight's history: one value per recorded sample (a stroke cycle's
/// start, with the command given for that cycle).
pub const LOG_COLUMNS: [Column<Sample>; 33] = [
    col("t_s", "s", "time", |s| s.state.time),
    col("x_m", "m", "position of the centre of mass, world X", |s| s.state.position.x),
    col("y_m", "m", "world Y", |s| s.state.position.y),
    col("z_m", "m", "world Z", |s| s.state.position.z),
    col("x_ref_m", "m", "the reference position, X", |s| s.reference.x),
    col("y_ref_m", "m", "the reference position, Y", |s| s.reference.y),
    col("z_ref_m", "m", "the reference position, Z", |s| s.reference.z),
    col("vx_mps", "m/s", "mean velocity over the last cycle, world X", |s| s.state.mean_velocity.x),
    col("vy_mps", "m/s", "mean velocity, world Y", |s| s.state.mean_velocity.y),
    col("vz_mps", "m/s", "mean velocity, world Z", |s| s.state.mean_velocity.z),
    col("roll", "rad", "attitude, intrinsic X-Y'-Z''", |s| s.state.roll_pitch_yaw()[0]),
    col("pitch", "rad", "positive nose down", |s| s.state.roll_pitch_yaw()[1]),
    col("yaw", "rad", "yaw", |s| s.state.roll_pitch_yaw()[2]),
    col("rate_x", "rad/s", "body angular velocity at the sample, x", |s| s.state.rates.x),
    col("rate_y", "rad/s", "body angular velocity, y", |s| s.state.rates.y),
    col("rate_z", "rad/s", "body angular velocity, z", |s| s.state.rates.z),
    col("cmd_omega", "rad/s", "stroke angular frequency command", |s| s.command.omega),
    col("cmd_bias", "rad", "stroke bias command", |s| s.command.bias),
    col("cmd_krot_r", "N*m/rad", "stiffness command, right wing", |s| s.command.impedance[0].krot),
    col("cmd_krot_l", "N*m/rad", "stiffness command, left wing", |s| s.command.impedance[1].krot),
    col("cmd_psi0_r", "rad", "spring equilibrium command, right wing", |s| s.command.impedance[0].psi0),
    col("cmd_psi0_l", "rad", "spring equilibrium command, left wing", |s| s.command.impedance[1].psi0),
    col("cmd_split_r", "1", "split-cycle fraction, right wing", |s| s.command.split[0]),
    col("cmd_split_l", "1", "split-cycle fraction, left wing", |s| s.command.split[1]),
    col("krot_r", "N*m/rad", "filtered stiffness, right wing", |s| s.state.wings[0].krot()),
    col("krot_l", "N*m/rad", "filtered stiffness, left wing", |s| s.state.wings[1].krot()),
    col("psi0_r", "rad", "filtered spring equilibrium, right wing", |s| s.state.wings[0].psi0),
    col("psi0_l", "rad", "filtered spring equilibrium, left wing", |s| s.state.wings[1].psi0),
    col("bias", "rad", "filtered stroke bias", |s| s.state.bias),
    col("energy_J", "J", "cumulative energy E_IM (§4)", |s| s.state.energy.total()),
    col("energy_stroke_J", "J", "its stroke part", |s| s.state.energy.stroke),
    col("energy_impedance_J", "J", "its impedance part", |s| s.state.energy.impedance),
    col("energy_pitch_J", "J", "E_psi so far, an active pitch actuator's (§4; not in energy_J)", |s| s.energy_pitch_J),
];

impl Record for Sample {
    const COLUMNS: &'static [Column<Self>] = &LOG_COLUMNS;
}

/// The longest flight [`fly`] flies (s): an hour, 90,000 stroke cycles and some ten seconds
/// of computing. A longer one (a waypoint at t = 1e6 s, or a duration of 1e308 s) would run
/// for days, uninterruptibly, and is refused.
pub const MAX_DURATION_S: f64 = 3600.0;

/// Flies the built-in maneuver or waypoint file `maneuver` (see [`Maneuver::named`]) with
/// the baseline `controller` ("mim" or "scfm") from the periodic hover start, for
/// `duration_s` (default: the maneuver's own). Returns the maneuver (for its name) and the log.
pub fn fly(
    p: &Params,
    flight: &FlightConfig,
    controller: &str,
    maneuver: &str,
    duration_s: Option<f64>,
    record: bool,
) -> Result<(Maneuver, FlightLog), Error> {
    p.validate()?;
    flight.validate()?;
    let m = Maneuver::named(maneuver)?;
    if duration_s.is_none() && m.duration > MAX_DURATION_S {
        return Err(Error::Invalid(format!(
            "the maneuver {maneuver:?} lasts {} s, longer than a flight may: give a duration_s in (0, {MAX_DURATION_S}] s",
            m.duration
        )));
    }
    let until = duration_s.unwrap_or(m.duration);
    check_field("duration_s", until, Range::Closed(f64::MIN_POSITIVE, MAX_DURATION_S), "s")?;
    let c = baseline(controller, p, flight)?;
    let start = VehicleState::hover_start(p)?;
    let log = fly_from(p, c.as_ref(), &m, &flight.limits, start, until, &Disturbance::default(), record)?;
    Ok((m, log))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start(p: &Params) -> VehicleState {
        VehicleState::hover_start(p).unwrap()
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
            assert!(!log.summary.lost_control, "{name}");
            assert!(log.summary.max_error_m < 5e-3, "{name}: {:?}", log.summary);
            assert!(log.summary.energy_J > 0.0);
        }
    }

    #[test]
    fn a_flights_active_pitch_energy_is_the_sum_of_its_cycles_and_stays_out_of_its_energy() {
        // 0.21 s is not a whole number of 25 Hz cycles: the last one is a part.
        let (p, cfg) = (Params::default(), FlightConfig::default());
        let (_, log) = fly(&p, &cfg, "scfm", "hover", Some(0.21), true).unwrap();
        let mut sum = 0.0;
        for (i, s) in log.samples.iter().enumerate() {
            assert_eq!(s.energy_pitch_J, sum, "the history is cumulative from the start");
            let fraction = match CyclePart::until(&p, &s.command, s.state.time, 0.21) {
                CyclePart::Part(f) => f,
                _ => 1.0,
            };
            assert_eq!(fraction < 1.0, i + 1 == log.samples.len());
            sum += crate::vehicle::pitch_energy(&p, &s.state, &s.command, &Disturbance::default(), fraction).unwrap();
        }
        let summary = &log.summary;
        assert!(sum > 0.0 && summary.energy_pitch_J == sum, "{} against {sum}", summary.energy_pitch_J);
        assert_eq!(summary.energy_J, summary.energy_stroke_J, "SCFM: no impedance term, and no E_psi");
        // The other readings: E_psi is the first; the net work is at most the positive work,
        // which is at most the magnitude; a magnitude is never negative.
        let r = &summary.pitch_readings;
        assert_eq!(r.spring_J, summary.energy_pitch_J);
        assert!(r.spring_net_J <= r.spring_positive_J && r.spring_positive_J <= r.spring_J);
        assert!(r.spring_damper_J > 0.0 && r.aero_J > 0.0 && r.inertial_J > 0.0);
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
            assert_eq!((&second.last, &second.end), (&whole.last, &whole.end), "{name}");
            assert!(first.summary.energy_J > 0.0 && second.summary.energy_J > 0.0);
            // The first flight's energy up to where the second resumed, and the second's.
            let sum = first.last.energy.total() - start(&p).energy.total() + second.summary.energy_J;
            assert!((sum - whole.summary.energy_J).abs() <= 1e-12 * whole.summary.energy_J, "{name}");
            for log in [&first, &second, &whole] {
                assert!(log.last.time <= log.end.time, "{name}");
            }
        }
    }

    #[test]
    fn leaving_the_box_is_lost_control_not_a_crash() {
        let p = Params::default();
        let mut cfg = FlightConfig::default();
        cfg.limits.error_box_m[0] = 0.01;
        let c = baseline("mim", &p, &cfg).unwrap();
        let m = Maneuver::builtin("forward").unwrap();
        let log = fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 15.0, &Disturbance::default(), true).unwrap();
        let reason = log.summary.lost_control_reason.expect("left the box");
        assert!(log.summary.lost_control && reason.contains("flight box"), "{reason}");
        assert!(log.summary.duration_s < 15.0 && log.summary.energy_J.is_finite());
    }

    #[test]
    fn a_violent_disturbance_tumbles_the_vehicle() {
        let p = Params::default();
        let cfg = FlightConfig::default();
        let c = baseline("scfm", &p, &cfg).unwrap();
        let m = Maneuver::builtin("hover").unwrap();
        let kick = Disturbance { torque: Vector3::new(2e-3, 0.0, 0.0), ..Disturbance::default() };
        let log = fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 2.0, &kick, false).unwrap();
        let reason = log.summary.lost_control_reason.expect("tumbled");
        assert!(reason.contains("tumbled"), "{reason}");
        assert!(log.summary.rms_error_m.is_finite());
    }

    #[test]
    fn both_baselines_hold_10_mps_forward_flight_for_25_s() {
        // The "done when" of forward flight: no loss of control over 25 s, 10 +- 0.5 m/s
        // over the last 5 s, altitude within 0.1 m throughout, body pitch steady at the end.
        let p = Params::default();
        let cfg = FlightConfig::default();
        let m = Maneuver::builtin("forward").unwrap();
        for name in ["mim", "scfm"] {
            let c = baseline(name, &p, &cfg).unwrap();
            let log =
                fly_from(&p, c.as_ref(), &m, &cfg.limits, start(&p), 25.0, &Disturbance::default(), true).unwrap();
            assert!(!log.summary.lost_control, "{name}: {:?}", log.summary);
            let tail: Vec<&Sample> = log.samples.iter().filter(|s| s.state.time >= 20.0).collect();
            let speed = tail.iter().map(|s| s.state.mean_velocity.x).sum::<f64>() / tail.len() as f64;
            assert!((speed - 10.0).abs() <= 0.5, "{name}: {speed} m/s");
            let dz = log.samples.iter().map(|s| (s.state.position.z - s.reference.z).abs()).fold(0.0, f64::max);
            assert!(dz <= 0.1, "{name}: altitude error {dz} m");
            let pitch: Vec<f64> = tail.iter().map(|s| s.state.roll_pitch_yaw()[1]).collect();
            let spread =
                pitch.iter().cloned().fold(f64::MIN, f64::max) - pitch.iter().cloned().fold(f64::MAX, f64::min);
            assert!(spread < 1f64.to_radians(), "{name}: pitch spread {} deg", spread.to_degrees());
            assert!(pitch[0] > 10f64.to_radians(), "{name}: the body pitches forward to fly fast");
        }
    }

    #[test]
    fn every_flight_lasts_exactly_its_duration() {
        let p = Params::default();
        let cfg = FlightConfig::default();
        for name in ["mim", "scfm"] {
            for (maneuver, until) in [("hover", 1.0), ("square", 2.345)] {
                let (_, log) = fly(&p, &cfg, name, maneuver, Some(until), false).unwrap();
                assert!((log.summary.duration_s - until).abs() < 1e-9, "{name} {maneuver}: {}", log.summary.duration_s);
                assert!(log.last.time <= log.end.time && log.end.time - log.last.time < 0.05);
            }
        }
    }
}
