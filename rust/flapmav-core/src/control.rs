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

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{check_field, Error, Range};
use crate::fields::{json_error, toml_error, value_error};
use crate::maneuver::Reference;
use crate::params::Params;
use crate::trim::trim;
use crate::vehicle::{CycleCommand, VehicleState, LEFT, RIGHT};

/// The default gains and limits, as shipped in `config/flight.toml`.
pub const DEFAULT_FLIGHT_TOML: &str = include_str!("../config/flight.toml");

/// The pitch loop and its reference (both controllers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PitchGains {
    /// Stroke bias per pitch error (rad/rad).
    pub kp: f64,
    /// Stroke bias per pitch rate (rad per rad/s).
    pub kd: f64,
    /// Limit of |beta_phi| (rad).
    pub bias_max: f64,
    /// Limit of |pitch_ref| (rad).
    pub ref_max: f64,
    /// The share of the forward force asked for that the thrust channel supplies; the body
    /// tilt supplies the rest (1).
    pub thrust_share: f64,
}

/// The steering mode (thesis §6.2.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteerGains {
    /// Steering acts when the bearing of the reference deviates from the heading line by
    /// more than this (rad).
    pub deadband: f64,
    /// ... and the reference is at least this far away, horizontally (m).
    pub min_distance_m: f64,
    /// The largest share of a thrust command's range (psi0, or the split) that yawing may
    /// take; the common command keeps the rest (1).
    pub yaw_share: f64,
    /// MIM: the psi0 of the two wings is set apart by +-(mim_yaw * deviation) (rad/rad).
    pub mim_yaw: f64,
    /// MIM: |psi0| on the side the body has rolled to is divided by 1 + mim_roll * |roll|
    /// (1/rad; the thesis's eta).
    pub mim_roll: f64,
    /// MIM: and dK of the two wings is set apart by +-(mim_roll_dk * (roll - roll_ref)),
    /// the lower side softer (more lift): not in the thesis (see [`Mim`]) (1/rad).
    pub mim_roll_dk: f64,
    /// MIM: the roll reference from the lateral error, roll_ref = mim_lateral . [lateral
    /// error (m), its rate (m/s)] (rad per m, rad per m/s): not in the thesis.
    pub mim_lateral: [f64; 2],
    /// MIM: the limit of |roll_ref| (rad).
    pub mim_roll_max: f64,
    /// SCFM: the split of the two wings is set apart by +-(scfm_yaw * deviation) (1/rad).
    pub scfm_yaw: f64,
}

/// MIM gains: full-state LQR rows and feed-forward slopes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MimGains {
    /// dK = dK_ff - (lift . [Z error (m), Zdot error (m/s), filtered dK - dK_ff]).
    pub lift: [f64; 3],
    /// psi0 = psi0_ff - (thrust . [forward error (m), its rate (m/s), filtered psi0 - psi0_ff]), rad.
    pub thrust: [f64; 3],
    /// dK_ff = lift_ff * (lift asked for - body weight): dK per N.
    pub lift_ff: f64,
    /// psi0_ff = thrust_ff * thrust asked for: rad per N.
    pub thrust_ff: f64,
}

/// SCFM gains and limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScfmGains {
    /// omega = omega_nominal + omega_ff - (lift . [Z error (m), Zdot error (m/s)]), rad/s.
    pub lift: [f64; 2],
    /// split = 0.5 + split_ff - (thrust . [forward error (m), its rate (m/s)]).
    pub thrust: [f64; 2],
    /// omega_ff = lift_ff * (lift asked for - body weight): rad/s per N.
    pub lift_ff: f64,
    /// split_ff = thrust_ff * thrust asked for: per N.
    pub thrust_ff: f64,
    /// Lower limit of omega (rad/s).
    pub omega_min: f64,
    /// Upper limit of omega (rad/s).
    pub omega_max: f64,
    /// Lower limit of the split.
    pub split_min: f64,
    /// Upper limit of the split.
    pub split_max: f64,
}

/// Where a flight loses control.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightLimits {
    /// Half-widths of the flight box, which moves with the reference position: a flight
    /// whose |p - p_ref| exceeds one of them along a world axis has lost control (m).
    pub error_box_m: [f64; 3],
    /// Largest angle between body z and world Z before the vehicle counts as tumbled (rad).
    pub max_tilt: f64,
}

impl FlightLimits {
    /// Whether a vehicle at `position` is outside the box around `reference`.
    pub fn outside(&self, position: &Vector3<f64>, reference: &Vector3<f64>) -> bool {
        (0..3).any(|i| {
            let off = (position[i] - reference[i]).abs();
            off.is_nan() || off > self.error_box_m[i]
        })
    }
}

/// Everything of a flight that is not the model: gains and limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightConfig {
    /// Pitch loop and reference, both controllers.
    pub pitch: PitchGains,
    /// Steering, both controllers.
    pub steer: SteerGains,
    /// MIM lift and thrust.
    pub mim: MimGains,
    /// SCFM lift and thrust.
    pub scfm: ScfmGains,
    /// Lost-control limits.
    pub limits: FlightLimits,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self::from_toml_str(DEFAULT_FLIGHT_TOML).expect("the shipped config/flight.toml is valid")
    }
}

impl FlightConfig {
    /// Parses and checks a complete flight config.
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        let c: FlightConfig = toml::from_str(text).map_err(|e| toml_error::<FlightConfig>(text, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Parses and checks a complete flight config given as JSON.
    pub fn from_json_str(text: &str) -> Result<Self, Error> {
        let c: FlightConfig = serde_json::from_str(text).map_err(|e| json_error::<FlightConfig>(text, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Loads a flight config (TOML) from a file.
    pub fn from_path(path: &std::path::Path) -> Result<Self, Error> {
        let text =
            std::fs::read_to_string(path).map_err(|e| Error::Config(format!("cannot read {}: {e}", path.display())))?;
        Self::from_toml_str(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))
    }

    /// This config with whole sections replaced: `sections` maps a section's name (`pitch`,
    /// `mim`, `scfm`, `limits`) to a JSON object of all its fields. The result is checked.
    pub fn with_sections(
        &self,
        sections: impl IntoIterator<Item = (String, serde_json::Value)>,
    ) -> Result<Self, Error> {
        let mut map = match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => unreachable!("a flight config serialises to an object"),
        };
        map.extend(sections);
        let doc = serde_json::Value::Object(map);
        let c: FlightConfig = serde_json::from_value(doc.clone()).map_err(|e| value_error::<FlightConfig>(&doc, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks that every number is finite and every limit is in its range, naming the
    /// field, its value and the range at fault.
    pub fn validate(&self) -> Result<(), Error> {
        let (p, st, m, s, l) = (&self.pitch, &self.steer, &self.mim, &self.scfm, &self.limits);
        let finite: Vec<(String, f64)> = [
            ("pitch.kp", p.kp),
            ("pitch.kd", p.kd),
            ("steer.mim_yaw", st.mim_yaw),
            ("steer.scfm_yaw", st.scfm_yaw),
            ("mim.lift_ff", m.lift_ff),
            ("mim.thrust_ff", m.thrust_ff),
            ("scfm.lift_ff", s.lift_ff),
            ("scfm.thrust_ff", s.thrust_ff),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .chain(m.lift.iter().enumerate().map(|(i, &v)| (format!("mim.lift[{i}]"), v)))
        .chain(m.thrust.iter().enumerate().map(|(i, &v)| (format!("mim.thrust[{i}]"), v)))
        .chain(s.lift.iter().enumerate().map(|(i, &v)| (format!("scfm.lift[{i}]"), v)))
        .chain(s.thrust.iter().enumerate().map(|(i, &v)| (format!("scfm.thrust[{i}]"), v)))
        .collect();
        for (name, v) in &finite {
            if !v.is_finite() {
                return Err(Error::Invalid(format!("flight config: {name} = {v} must be finite")));
            }
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        let ranged: Vec<(String, f64, Range, &'static str)> = [
            ("pitch.bias_max", p.bias_max, Range::Open(0.0, half_pi), "rad"),
            ("pitch.ref_max", p.ref_max, Range::Open(0.0, half_pi), "rad"),
            ("pitch.thrust_share", p.thrust_share, Range::Closed(0.0, 1.0), "1"),
            ("steer.deadband", st.deadband, Range::Closed(0.0, half_pi), "rad"),
            ("steer.min_distance_m", st.min_distance_m, Range::NonNegative, "m"),
            ("steer.yaw_share", st.yaw_share, Range::Closed(0.0, 1.0), "1"),
            ("steer.mim_roll", st.mim_roll, Range::NonNegative, "1/rad"),
            ("steer.mim_roll_dk", st.mim_roll_dk, Range::NonNegative, "1/rad"),
            ("steer.mim_lateral[0]", st.mim_lateral[0], Range::NonNegative, "rad/m"),
            ("steer.mim_lateral[1]", st.mim_lateral[1], Range::NonNegative, "rad*s/m"),
            ("steer.mim_roll_max", st.mim_roll_max, Range::Open(0.0, half_pi), "rad"),
            ("scfm.omega_min", s.omega_min, Range::Positive, "rad/s"),
            ("scfm.omega_max", s.omega_max, Range::Positive, "rad/s"),
            ("scfm.split_min", s.split_min, Range::Open(0.0, 1.0), "1"),
            ("scfm.split_max", s.split_max, Range::Open(0.0, 1.0), "1"),
            ("limits.max_tilt", l.max_tilt, Range::Closed(0.0, std::f64::consts::PI), "rad"),
        ]
        .into_iter()
        .map(|(k, v, r, u)| (k.to_owned(), v, r, u))
        .chain(
            l.error_box_m
                .iter()
                .enumerate()
                .map(|(i, &v)| (format!("limits.error_box_m[{i}]"), v, Range::Positive, "m")),
        )
        .collect();
        for (name, v, range, unit) in ranged {
            check_field(&format!("flight config: {name}"), v, range, unit)?;
        }
        let ordered = [
            ("scfm.omega_min < scfm.omega_max", s.omega_min, s.omega_max),
            ("scfm.split_min < scfm.split_max", s.split_min, s.split_max),
        ];
        for (rule, lo, hi) in ordered {
            if lo >= hi {
                return Err(Error::Invalid(format!("flight config: {rule} does not hold ({lo} >= {hi})")));
            }
        }
        Ok(())
    }
}

/// What a baseline controller looks at: errors against the reference, the reference's
/// velocity and acceleration (world axes), the body's heading, roll and pitch, and the
/// filtered impedance. Built from a vehicle's state, or from an environment's observation,
/// so that the same controller flies both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlInput {
    /// Position minus reference position, world axes (m).
    pub error: Vector3<f64>,
    /// Mean velocity over the last cycle minus reference velocity, world axes (m/s).
    pub error_rate: Vector3<f64>,
    /// The reference's velocity, world axes (m/s).
    pub ref_velocity: Vector3<f64>,
    /// The reference's acceleration, world axes (m/s^2).
    pub ref_acceleration: Vector3<f64>,
    /// Heading: the angle of the body's x axis projected on the horizontal, from world X
    /// toward world Y (rad).
    pub heading: f64,
    /// Roll about the body's x axis, positive when the right side is down (rad).
    pub roll: f64,
    /// Body pitch: the nose's angle below the horizontal (rad), positive nose down.
    pub pitch: f64,
    /// Mean pitch rate over the last cycle (rad/s).
    pub pitch_rate: f64,
    /// Mean over the wings of log10(k_rot / k_op), filtered.
    pub dk_filtered: f64,
    /// Mean over the wings of psi0 (rad), filtered.
    pub psi0_filtered: f64,
}

/// Heading, pitch and roll (see [`ControlInput`]): the Z-Y'-X'' angles of the attitude, from
/// the body's x and y axes in world axes (the first two columns of the body-to-world
/// rotation). These, not the X-Y'-Z'' angles of the logs (§3.1), are what the controllers
/// feed back: once the body has yawed, an X-Y'-Z'' "pitch" is a tilt toward world X, which
/// need no longer be where the nose points. With no yaw and no roll the two pitches agree.
pub fn heading_pitch_roll(body_x: &Vector3<f64>, body_y: &Vector3<f64>) -> [f64; 3] {
    let body_z = body_x.cross(body_y);
    [body_x.y.atan2(body_x.x), (-body_x.z).clamp(-1.0, 1.0).asin(), body_y.z.atan2(body_z.z)]
}

impl ControlInput {
    /// The input of a controller trimmed at `k_op`, for `state` tracking `r`.
    pub fn new(state: &VehicleState, r: &Reference, k_op: f64) -> Self {
        let n = state.wings.len() as f64;
        let rot = state.attitude.to_rotation_matrix();
        let [heading, pitch, roll] = heading_pitch_roll(&rot.matrix().column(0).into(), &rot.matrix().column(1).into());
        ControlInput {
            error: state.position - r.position,
            error_rate: state.mean_velocity - r.velocity,
            ref_velocity: r.velocity,
            ref_acceleration: r.acceleration,
            heading,
            roll,
            pitch,
            pitch_rate: state.mean_rates.y,
            dk_filtered: state.wings.iter().map(|w| w.log10_krot).sum::<f64>() / n - k_op.log10(),
            psi0_filtered: state.wings.iter().map(|w| w.psi0).sum::<f64>() / n,
        }
    }

    /// A world vector in the heading frame: (forward, lateral, up).
    fn along_heading(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (sin, cos) = self.heading.sin_cos();
        Vector3::new(cos * v.x + sin * v.y, -sin * v.x + cos * v.y, v.z)
    }

    /// The error and its rate in the heading frame.
    fn errors(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.along_heading(&self.error), self.along_heading(&self.error_rate))
    }
}

/// The body of the vehicle, as far as the force allocation needs it (from [`Params`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Body {
    mass: f64,
    g: f64,
    b_v: f64,
}

impl Body {
    fn of(p: &Params) -> Self {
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
fn allocate(body: &Body, g: &PitchGains, c: &ControlInput) -> Allocation {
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
fn steering_deviation(g: &SteerGains, c: &ControlInput) -> f64 {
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

/// A baseline controller: one command per stroke cycle from the state at its start.
pub trait Controller: Send + Sync {
    /// Its name in tables ("mim", "scfm").
    fn name(&self) -> &'static str;
    /// The hover stiffness it is trimmed at (N*m/rad).
    fn k_op(&self) -> f64;
    /// The command for a cycle, from what the controller sees.
    fn command_from(&self, input: &ControlInput) -> CycleCommand;
    /// The command for the cycle that starts at `state`, tracking `reference`.
    fn command(&self, state: &VehicleState, reference: &Reference) -> CycleCommand {
        self.command_from(&ControlInput::new(state, reference, self.k_op()))
    }
}

/// The pitch PD (§6): beta = kp * (pitch - pitch_ref) + kd * pitch_rate, limited; the rate
/// is the mean over the last cycle. Positive pitch is nose down (§3.1), and a forward bias
/// moves the centre of pressure ahead of the centre of mass, where lift turns the nose up:
/// so the signs are positive.
fn pitch_bias(g: &PitchGains, input: &ControlInput, pitch_ref: f64) -> f64 {
    (g.kp * (input.pitch - pitch_ref) + g.kd * input.pitch_rate).clamp(-g.bias_max, g.bias_max)
}

/// Controller 1 of the thesis: mechanical impedance manipulation (with the roll loop of the
/// module docs when `steer.mim_roll_dk` > 0).
#[derive(Clone, Debug)]
pub struct Mim {
    gains: FlightConfig,
    body: Body,
    k_op: f64,
    omega: f64,
    krot_range: (f64, f64),
    psi0_max: f64,
}

impl Mim {
    /// MIM for the vehicle `p`, trimmed at its own k_op.
    pub fn new(p: &Params, gains: &FlightConfig) -> Result<Self, Error> {
        Ok(Self::trimmed(p, gains, trim(p)?.k_op))
    }

    /// MIM for the vehicle `p` whose k_op is known.
    pub fn trimmed(p: &Params, gains: &FlightConfig, k_op: f64) -> Self {
        Mim {
            gains: gains.clone(),
            body: Body::of(p),
            k_op,
            omega: p.stroke_omega,
            krot_range: (p.krot_min, p.krot_max),
            psi0_max: p.psi0_max,
        }
    }
}

impl Controller for Mim {
    fn name(&self) -> &'static str {
        "mim"
    }

    fn k_op(&self) -> f64 {
        self.k_op
    }

    fn command_from(&self, c: &ControlInput) -> CycleCommand {
        let (e, de) = c.errors();
        let (g, st) = (&self.gains.mim, &self.gains.steer);
        let f = allocate(&self.body, &self.gains.pitch, c);
        let dk_ff = g.lift_ff * (f.lift_N - self.body.mass * self.body.g);
        let psi0_ff = g.thrust_ff * f.thrust_N;
        let dk = dk_ff - (g.lift[0] * e.z + g.lift[1] * de.z + g.lift[2] * (c.dk_filtered - dk_ff));
        let psi0 = psi0_ff - (g.thrust[0] * e.x + g.thrust[1] * de.x + g.thrust[2] * (c.psi0_filtered - psi0_ff));
        // The roll loop through the springs: the lower side softer, so that it lifts more
        // (lift falls with k_rot on the stiff side of its peak, §5.2); positive roll is the
        // right side down, which tilts the lift to the right (-lateral). Its reference
        // tilts the lift against the lateral error.
        let roll_ref = (st.mim_lateral[0] * e.y + st.mim_lateral[1] * de.y).clamp(-st.mim_roll_max, st.mim_roll_max);
        let roll_dk = st.mim_roll_dk * (c.roll - roll_ref);
        let krot = [dk - roll_dk, dk + roll_dk]
            .map(|d| (self.k_op * 10f64.powf(d)).clamp(self.krot_range.0, self.krot_range.1));
        // Steering: a positive deviation (reference to the left) pushes the right wing
        // forward (thrust falls with psi0, §5.3) and the left one back. Yawing comes first:
        // the common psi0 gets what the limit leaves.
        let yaw_max = st.yaw_share * self.psi0_max;
        let yaw = (st.mim_yaw * steering_deviation(st, c)).clamp(-yaw_max, yaw_max);
        let room = self.psi0_max - yaw.abs();
        let psi0 = psi0.clamp(-room, room);
        let mut psi0s = [psi0 - yaw, psi0 + yaw];
        // The roll correction, on the side the body has rolled to (positive roll: the right).
        let lower = if c.roll > 0.0 { RIGHT } else { LEFT };
        psi0s[lower] /= 1.0 + st.mim_roll * c.roll.abs();
        let mut cmd = CycleCommand::symmetric(0.0, 0.0, self.omega, 0.5, pitch_bias(&self.gains.pitch, c, f.pitch_ref));
        for ((imp, psi0), krot) in cmd.impedance.iter_mut().zip(psi0s).zip(krot) {
            (imp.krot, imp.psi0) = (krot, psi0);
        }
        cmd
    }
}

/// Controller 2 of the thesis: split-cycle constant-period frequency modulation.
#[derive(Clone, Debug)]
pub struct Scfm {
    gains: FlightConfig,
    body: Body,
    k_op: f64,
    omega: f64,
}

impl Scfm {
    /// SCFM for the vehicle `p`, its wings held at k_op.
    pub fn new(p: &Params, gains: &FlightConfig) -> Result<Self, Error> {
        Ok(Self::trimmed(p, gains, trim(p)?.k_op))
    }

    /// SCFM for the vehicle `p` whose k_op is known.
    pub fn trimmed(p: &Params, gains: &FlightConfig, k_op: f64) -> Self {
        Scfm { gains: gains.clone(), body: Body::of(p), k_op, omega: p.stroke_omega }
    }
}

impl Controller for Scfm {
    fn name(&self) -> &'static str {
        "scfm"
    }

    fn k_op(&self) -> f64 {
        self.k_op
    }

    fn command_from(&self, c: &ControlInput) -> CycleCommand {
        let (e, de) = c.errors();
        let (g, st) = (&self.gains.scfm, &self.gains.steer);
        let f = allocate(&self.body, &self.gains.pitch, c);
        let omega_ff = g.lift_ff * (f.lift_N - self.body.mass * self.body.g);
        let split_ff = g.thrust_ff * f.thrust_N;
        let omega = (self.omega + omega_ff - (g.lift[0] * e.z + g.lift[1] * de.z)).clamp(g.omega_min, g.omega_max);
        let split = 0.5 + split_ff - (g.thrust[0] * e.x + g.thrust[1] * de.x);
        // Steering: a positive deviation pushes the right wing forward (thrust falls with
        // the split, §5.4.1) and the left one back. Yawing comes first: the common split
        // gets what the limits leave.
        let yaw_max = st.yaw_share * 0.5 * (g.split_max - g.split_min);
        let yaw = (st.scfm_yaw * steering_deviation(st, c)).clamp(-yaw_max, yaw_max);
        let split = split.clamp(g.split_min + yaw.abs(), g.split_max - yaw.abs());
        let mut cmd =
            CycleCommand::symmetric(self.k_op, 0.0, omega, 0.5, pitch_bias(&self.gains.pitch, c, f.pitch_ref));
        cmd.split = [split - yaw, split + yaw];
        cmd
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_shipped_config_parses_and_bad_ones_are_refused() {
        let c = FlightConfig::default();
        assert_eq!(c.scfm.split_min, 0.4);
        let bad = DEFAULT_FLIGHT_TOML.replace("split_min = 0.4", "split_min = 0.7");
        assert!(FlightConfig::from_toml_str(&bad).unwrap_err().to_string().contains("split_min"));
        let share = DEFAULT_FLIGHT_TOML.replace("thrust_share = 0.5", "thrust_share = 1.5");
        let msg = FlightConfig::from_toml_str(&share).unwrap_err().to_string();
        assert!(msg.contains("pitch.thrust_share = 1.5") && msg.contains("[0, 1]"), "{msg}");
        let unknown = format!("{DEFAULT_FLIGHT_TOML}\n[extra]\nx = 1\n");
        assert!(FlightConfig::from_toml_str(&unknown).is_err());
    }

    #[test]
    fn a_section_with_a_value_of_the_wrong_type_is_refused_by_name() {
        // Found from Python: FlightConfig(pitch={"kp": "x"}) said "config: invalid type:
        // string \"x\", expected f64", naming no field.
        let c = FlightConfig::default();
        let mut pitch = serde_json::to_value(&c.pitch).unwrap();
        pitch["kp"] = serde_json::json!("x");
        let e = c.with_sections([("pitch".to_owned(), pitch)]).unwrap_err().to_string();
        assert!(e.starts_with("config: pitch.kp: invalid type: string"), "{e}");
        let e = c.with_sections([("pitch".to_owned(), serde_json::json!({"kp": 1.0}))]).unwrap_err().to_string();
        assert!(e.contains("missing field"), "{e}");
    }

    #[test]
    fn a_nan_omega_max_is_refused_by_name() {
        // Found by tests/properties.rs: scfm.omega_max = NaN passed (NaN fails every
        // comparison, so omega_min < omega_max did not catch it) and SCFM's clamp panicked.
        for bad in ["nan", "inf", "-1.0", "0.0"] {
            let text = DEFAULT_FLIGHT_TOML.replace("omega_max = 179.0707812546182", &format!("omega_max = {bad}"));
            let e = FlightConfig::from_toml_str(&text).unwrap_err().to_string();
            assert!(e.starts_with("flight config: scfm.omega_max = ") && e.contains("(0, inf) rad/s"), "{e}");
        }
    }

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

    #[test]
    fn heading_pitch_and_roll_read_back_an_attitude() {
        let (h, pt, r) = (0.7, 0.2, -0.1);
        // Z-Y'-X'': yaw about world Z, then pitch about the new y (nose down), then roll.
        let q = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), h)
            * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pt)
            * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r);
        let m = q.to_rotation_matrix();
        let got = heading_pitch_roll(&m.matrix().column(0).into(), &m.matrix().column(1).into());
        for (a, b) in got.iter().zip([h, pt, r]) {
            assert!((a - b).abs() < 1e-12, "{got:?}");
        }
    }
}
