//! Tests of the baselines' commands: the force allocation and pitch reference, the limits of
//! both controllers' outputs, and steering. (The config's and the attitude angles' tests sit
//! beside their code.)

use std::f64::consts::PI;

use nalgebra::Vector3;

use super::allocation::{allocate, Body};
use super::{ControlInput, Controller, FlightConfig, Mim, Scfm};
use crate::params::Params;
use crate::trim::trim;
use crate::vehicle::{VehicleState, LEFT, RIGHT};

#[test]
fn outputs_are_limited() {
    let p = Params::default();
    let c = FlightConfig::default();
    let mut s = VehicleState::hovering(&p, trim(&p).unwrap().k_op).unwrap();
    s.position = nalgebra::Vector3::new(-50.0, 0.0, -50.0); // far behind and below
    let r = crate::maneuver::Maneuver::builtin("hover").unwrap().reference(0.0);
    let m = Mim::new(&p, &c).unwrap().command(&s, &r);
    assert!(m.impedance[0].krot >= p.krot_min && m.impedance[0].psi0.abs() <= p.psi0_max + 1e-15);
    assert!(m.impedance[0].psi0 < 0.0, "behind the reference: push forward");
    let sc = Scfm::new(&p, &c).unwrap().command(&s, &r);
    assert_eq!((sc.omega, sc.split[0]), (c.scfm.omega_max, c.scfm.split_min));
}

fn input() -> ControlInput {
    ControlInput {
        error: Vector3::zeros(),
        error_rate: Vector3::zeros(),
        ref_velocity: Vector3::zeros(),
        ref_acceleration: Vector3::zeros(),
        heading: 0.0,
        roll: 0.0,
        pitch: 0.0,
        pitch_rate: 0.0,
        dk_filtered: 0.0,
        psi0_filtered: 0.0,
    }
}

#[test]
fn the_pitch_reference_tilts_the_lift_into_the_force_the_reference_asks_for() {
    let p = Params::default();
    let g = FlightConfig::default().pitch;
    let body = Body::of(&p);
    let hover = allocate(&body, &g, &input());
    assert_eq!((hover.pitch_ref, hover.thrust_N), (0.0, 0.0));
    assert!((hover.lift_N - p.weight_N()).abs() < 1e-15);
    // Cruise at 10 m/s along a heading of 90 deg: drag b_v v^2 ahead, the weight up.
    let c = ControlInput { heading: PI / 2.0, ref_velocity: Vector3::new(0.0, 10.0, 0.0), ..input() };
    let a = allocate(&body, &g, &c);
    let (drag, w) = (p.b_v * 100.0, p.weight_N());
    let (sin, cos) = a.pitch_ref.sin_cos();
    // Lift along body z plus thrust along body x give the force asked for ...
    assert!((a.lift_N * sin + a.thrust_N * cos - drag).abs() < 1e-12);
    assert!((a.lift_N * cos - a.thrust_N * sin - w).abs() < 1e-12);
    // ... the thrust taking its share of the forward part, the tilt the rest.
    assert!((a.thrust_N - g.thrust_share * drag).abs() < 1e-12, "{a:?}");
    assert!(a.pitch_ref > 0.0 && a.pitch_ref < drag.atan2(w), "{a:?}");
    // Backwards, the nose goes up; the limit holds.
    let back = ControlInput { ref_acceleration: Vector3::new(-100.0, 0.0, 0.0), ..input() };
    assert_eq!(allocate(&body, &g, &back).pitch_ref, -g.ref_max);
}

#[test]
fn steering_yaws_toward_a_reference_off_the_heading_line_and_only_then() {
    let p = Params::default();
    let c = FlightConfig::default();
    let (mim, scfm) = (Mim::new(&p, &c).unwrap(), Scfm::new(&p, &c).unwrap());
    // The reference 1 m to the left: the right wing pushes forward, the left back.
    let left = ControlInput { error: Vector3::new(0.0, -1.0, 0.0), ..input() };
    let m = mim.command_from(&left);
    assert!(m.impedance[RIGHT].psi0 < 0.0 && m.impedance[LEFT].psi0 > 0.0, "{m:?}");
    let s = scfm.command_from(&left);
    assert!(s.split[RIGHT] < 0.5 && s.split[LEFT] > 0.5, "{s:?}");
    // Straight behind, or within the deadband, or too near: no steering.
    for e in [Vector3::new(1.0, 0.0, 0.0), Vector3::new(-1.0, -0.05, 0.0), Vector3::new(0.0, -0.05, 0.0)] {
        let i = ControlInput { error: e, ..input() };
        let m = mim.command_from(&i);
        assert_eq!(m.impedance[RIGHT].psi0, m.impedance[LEFT].psi0, "{e:?}");
        let s = scfm.command_from(&i);
        assert_eq!(s.split[RIGHT], s.split[LEFT], "{e:?}");
    }
    // Rolled to the right: the right wing's |psi0| is the smaller; the springs stay alike
    // unless the roll loop is on, which softens the right one.
    let rolled = ControlInput { roll: 0.05, ..left };
    let m = mim.command_from(&rolled);
    assert!(m.impedance[RIGHT].psi0.abs() < m.impedance[LEFT].psi0.abs(), "{m:?}");
    assert_eq!(m.impedance[RIGHT].krot, m.impedance[LEFT].krot);
    let mut looped = c.clone();
    looped.steer.mim_roll_dk = 5.0;
    looped.steer.mim_lateral = [0.4, 0.3];
    let m = Mim::new(&p, &looped).unwrap().command_from(&rolled);
    assert!(m.impedance[RIGHT].krot < m.impedance[LEFT].krot, "{m:?}");
    // ... and, level but left of its reference (lateral error > 0), rolls to the right:
    // the right wing lifts less, so its spring is the stiffer.
    let off = ControlInput { error: Vector3::new(0.0, 0.05, 0.0), ..input() };
    let m = Mim::new(&p, &looped).unwrap().command_from(&off);
    assert!(m.impedance[RIGHT].krot > m.impedance[LEFT].krot, "{m:?}");
}
