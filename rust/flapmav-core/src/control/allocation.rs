//! What both baselines compute alike, before each maps it onto its own inputs (MODEL.md §6):
//! the force that the reference asks for and how it is shared between the lift, the thrust
//! and the body's tilt (the pitch reference, [`Allocation`]); the pitch PD that drives the
//! stroke bias toward that reference; and the steering deviation, the bearing of the
//! reference off the heading line.

use super::config::{PitchGains, SteerGains};
use super::input::ControlInput;
use crate::params::Params;

/// The body of the vehicle, as far as the force allocation needs it (from [`Params`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Body {
    pub(super) mass: f64,
    pub(super) g: f64,
    pub(super) b_v: f64,
}

impl Body {
    pub(super) fn of(p: &Params) -> Self {
        Body { mass: p.m_body, g: p.g, b_v: p.b_v }
    }
}

/// How the force that the reference asks for is shared (§6, pitch reference).
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation {
    /// The body tilt at which lift and the thrust share supply the force (rad, nose down).
    pub pitch_ref: f64,
    /// The mean lift asked for, along body z (N).
    pub lift_N: f64,
    /// The mean thrust asked for, along body x (N).
    pub thrust_N: f64,
}

/// The force the reference asks the wings for in the heading's vertical plane,
/// F = m a_ref + b_v |v_ref| v_ref + m g Z (the body's equations of §3.3 at the reference's
/// motion), and how it is shared: the thrust channel takes `thrust_share` of its forward
/// part, the tilt of the lift the rest; the tilt is limited to `ref_max`, and the lift and
/// thrust are those that supply F at the tilt that results.
pub(super) fn allocate(body: &Body, g: &PitchGains, c: &ControlInput) -> Allocation {
    let v = c.along_heading(&c.ref_velocity);
    let a = c.along_heading(&c.ref_acceleration);
    let drag = v * (body.b_v * v.norm());
    let forward = body.mass * a.x + drag.x;
    let up = body.mass * (body.g + a.z) + drag.z;
    let force = forward.hypot(up);
    let share = (g.thrust_share * forward / force).clamp(-1.0, 1.0);
    let pitch_ref = (forward.atan2(up) - share.asin()).clamp(-g.ref_max, g.ref_max);
    let (sin, cos) = pitch_ref.sin_cos();
    // F in body axes at that tilt (body z = (sin, cos), body x = (cos, -sin) in the plane).
    Allocation { pitch_ref, lift_N: forward * sin + up * cos, thrust_N: forward * cos - up * sin }
}

/// How far the bearing of the reference deviates from the heading line (rad, positive to
/// the left), or 0 inside the steering deadband. The line is folded: a reference behind is
/// flown to backwards, not turned to, so that the sagittal maneuvers stay planar.
pub(super) fn steering_deviation(g: &SteerGains, c: &ControlInput) -> f64 {
    let e = c.along_heading(&c.error);
    let (ahead, left) = (-e.x, -e.y);
    if ahead.hypot(left) < g.min_distance_m {
        return 0.0;
    }
    let deviation = left.atan2(ahead.abs());
    if deviation.abs() > g.deadband {
        deviation
    } else {
        0.0
    }
}

/// The pitch PD (§6): beta = kp * (pitch - pitch_ref) + kd * pitch_rate, limited; the rate
/// is the mean over the last cycle. Positive pitch is nose down (§3.1), and a forward bias
/// moves the centre of pressure ahead of the centre of mass, where lift turns the nose up:
/// so the signs are positive.
pub(super) fn pitch_bias(g: &PitchGains, input: &ControlInput, pitch_ref: f64) -> f64 {
    (g.kp * (input.pitch - pitch_ref) + g.kd * input.pitch_rate).clamp(-g.bias_max, g.bias_max)
}
