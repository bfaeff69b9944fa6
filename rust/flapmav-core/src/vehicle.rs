//! The vehicle in flight: a 6-DoF rigid body with two passively pitching wings
//! (MODEL.md §3), advanced one stroke cycle at a time.
//!
//! - Frames (§3.1): body x forward, y left, z up, origin at the centre of mass; world X
//!   forward, Y left, Z up. `attitude` rotates body axes into world axes.
//! - The right wing is computed in its own axes as written in §3.2; the left wing is its
//!   mirror image in the body's x-z plane. Its inputs are mirrored into the right-wing
//!   frame (velocity y flipped, angular velocity as a pseudovector) and its force and
//!   centre of pressure mirrored back, so that equal commands give a mirror-symmetric
//!   flight to the last bit.
//! - Integration (§2.5, §3.3): the body, both wings, the filters and the energy are one
//!   state, advanced by RK4 substeps aligned with every stroke reversal of both wings. The
//!   body's rotational damping -b_omega/J Omega is stiff (b_omega/J_yaw = 2.6e4 1/s), so it
//!   is integrated exactly by exponential time differencing (ETDRK4); everything else,
//!   gyroscopic terms included, is classical RK4. The integrating-factor (Lawson) RK4 that
//!   the specification suggests is stable too, but it follows the forced yaw rate poorly at h*lambda
//!   ~ 6 (it missed the yaw rate by 25 % against a ten times finer step); ETDRK4 is exact for
//!   constant forcing and keeps fourth order. The accuracy of the choice is tested against a
//!   ten times finer step under an asymmetric disturbance.
//! - Two implementations of one cycle: [`step_cycle_plain`], the reference (nalgebra, libm,
//!   every case), and the lane kernel of `vehicle/lanes.rs` (structure of arrays, polynomial kernels,
//!   vectorised over vehicles), which [`step_cycle`], [`step_each`], [`step_each_part`] and [`step_batch`] take
//!   for every whole cycle: any stroke timing per vehicle and per wing, hover or relative
//!   airflow. Tests hold the two within 1e-12.
//! - Stroke bias (§2.1, §6): the commanded bias passes through the same 10 Hz low-pass as
//!   the impedance, as a continuous state, so phi stays continuous when the bias changes.
//!   Both wings share it. The sign s of each wing is that of its half-stroke; a moving bias
//!   shifts the true zero of phi_dot off the reversal by ~beta_dot/(A0 omega^2), where the
//!   forces, which scale with phi_dot^2, are negligible.

use std::f64::consts::PI;

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::aero::{self, PlaneForce};
use crate::average::{periodic_wing_state, WingCommand};
use crate::energy::{abs_simpson, PitchReadings, PITCH_CHANNELS};
use crate::error::{check_field, Error, Range};
use crate::fields::{Span, Table};
use crate::parallel::map_parts;
use crate::params::{Airflow, Params};
use crate::stroke::{Half, Stroke, StrokeKinematics};
use crate::wing::{wing_rates, FilterTarget, ImpedanceCommand, WingState};

mod lanes;
pub use lanes::{EXP_PER_SUBSTEP, FLOP_PER_SUBSTEP, SIN_COS_PER_SUBSTEP};

/// Index of the right wing in per-wing arrays.
pub const RIGHT: usize = 0;
/// Index of the left wing in per-wing arrays.
pub const LEFT: usize = 1;

/// Energy spent since the start of the flight, both wings together (§4), J.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Energy {
    /// E_stroke = sum over wings of the integral of P_phi.
    pub stroke: f64,
    /// The integral of |P_IM| over both wings.
    pub impedance: f64,
}

impl Energy {
    /// E_IM = E_stroke + the impedance term: the energy reported for a flight (§4). For a
    /// held impedance (SCFM) the second term is zero and this is E_stroke.
    pub fn total(&self) -> f64 {
        self.stroke + self.impedance
    }
}

/// The whole state of one vehicle: plain data, serialisable, so that a run can be saved
/// and resumed bit for bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Time since the start of the flight (s).
    pub time: f64,
    /// Position of the centre of mass in world axes (m).
    pub position: Vector3<f64>,
    /// Velocity of the centre of mass in body axes (m/s).
    pub velocity: Vector3<f64>,
    /// Rotation from body axes to world axes.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity Omega in body axes (rad/s).
    pub rates: Vector3<f64>,
    /// The wing joints, `[RIGHT, LEFT]`.
    pub wings: [WingState; 2],
    /// Filtered stroke bias beta_phi (rad), shared by both wings.
    pub bias: f64,
    /// Energy spent so far.
    pub energy: Energy,
    /// Mean velocity over the last cycle, world axes (m/s): its displacement over its
    /// period. The flapping shakes the body by some 0.4 m/s within a cycle, so this, not the
    /// instantaneous velocity, is what a controller should feed back.
    pub mean_velocity: Vector3<f64>,
    /// Mean angular velocity over the last cycle (rad/s): the rotation vector of its
    /// attitude change, in body axes, over its period.
    pub mean_rates: Vector3<f64>,
}

/// What both wings do over one stroke cycle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CycleCommand {
    /// Stroke angular frequency omega, shared by both wings so that they stay in phase (rad/s).
    pub omega: f64,
    /// Split-cycle fraction delta of each wing, `[RIGHT, LEFT]`.
    pub split: [f64; 2],
    /// Impedance command of each wing (the input of its 10 Hz filter).
    pub impedance: [ImpedanceCommand; 2],
    /// Commanded stroke bias beta_phi (rad), the input of the bias filter.
    pub bias: f64,
}

impl CycleCommand {
    /// Both wings alike: stiffness `krot`, equilibrium `psi0`, frequency `omega`, split `split`.
    pub fn symmetric(krot: f64, psi0: f64, omega: f64, split: f64, bias: f64) -> Self {
        let imp = ImpedanceCommand { krot, psi0 };
        CycleCommand { omega, split: [split; 2], impedance: [imp; 2], bias }
    }

    /// Checks the command against its physical ranges, naming the field at fault.
    pub fn validate(&self) -> Result<(), Error> {
        check_field("omega", self.omega, Range::Positive, "rad/s")?;
        check_field("bias", self.bias, Range::Open(-PI / 2.0, PI / 2.0), "rad")?;
        for (impedance, split) in self.impedance.into_iter().zip(self.split) {
            WingCommand { impedance, stroke: Stroke { amplitude: 1.0, omega: self.omega, split, bias: 0.0 } }
                .validate()?;
        }
        Ok(())
    }
}

/// External loads held over a cycle, for robustness studies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Disturbance {
    /// Force on the centre of mass, world axes (N).
    pub force: Vector3<f64>,
    /// Torque about the centre of mass, body axes (N*m).
    pub torque: Vector3<f64>,
}

impl VehicleState {
    /// Hovering at the origin, level, on the periodic orbit of the trimmed vehicle: both
    /// wings at stiffness `krot`, psi0 = 0 and the nominal stroke, their pitch already
    /// periodic. The flapping shakes the body within each cycle; starting it at rest would
    /// leave it a mean drift of some 0.4 m/s, so the start velocity and rates are those whose
    /// cycle means are zero (found by two corrections of one open-loop cycle each).
    pub fn hovering(p: &Params, krot: f64) -> Result<Self, Error> {
        let cmd = WingCommand {
            impedance: ImpedanceCommand { krot, psi0: 0.0 },
            stroke: Stroke { bias: 0.0, ..Stroke::nominal(p) },
        };
        let wing = periodic_wing_state(p, &cmd)?;
        let mut start = VehicleState {
            time: 0.0,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rates: Vector3::zeros(),
            wings: [wing; 2],
            bias: 0.0,
            energy: Energy::default(),
            mean_velocity: Vector3::zeros(),
            mean_rates: Vector3::zeros(),
        };
        let hold = CycleCommand::symmetric(krot, 0.0, p.stroke_omega, p.stroke_split, 0.0);
        for _ in 0..2 {
            let mut s = start.clone();
            step_cycle(p, &mut s, &hold, &Disturbance::default())?;
            let period = s.time;
            // Mean world velocity = displacement / T; mean rates = rotation vector / T.
            start.velocity -= s.position / period;
            start.rates -= s.attitude.scaled_axis() / period;
        }
        // A vehicle whose open-loop cycle diverges (e.g. b_omega = 9e307) has no hover start:
        // its corrections came out NaN.
        if !start.is_finite() {
            return Err(Error::NoSolution(format!(
                "no hover start at k_rot = {krot:e} N*m/rad: the open-loop hover cycle diverged (its state is not finite)"
            )));
        }
        Ok(start)
    }

    /// [`VehicleState::hovering`] at the vehicle's own hover trim k_op (§5, §7): where every
    /// flight starts.
    pub fn hover_start(p: &Params) -> Result<Self, Error> {
        Self::hovering(p, crate::trim::trim(p)?.k_op)
    }

    /// Roll, pitch and yaw (rad): intrinsic X-Y'-Z'' Tait-Bryan angles (§3.1), so that the
    /// attitude is Rx(roll) Ry(pitch) Rz(yaw). Positive pitch turns the nose down (about +y,
    /// which points left).
    pub fn roll_pitch_yaw(&self) -> [f64; 3] {
        let r = self.attitude.to_rotation_matrix();
        let m = r.matrix();
        [(-m[(1, 2)]).atan2(m[(2, 2)]), m[(0, 2)].clamp(-1.0, 1.0).asin(), (-m[(0, 1)]).atan2(m[(0, 0)])]
    }

    /// The angle between the body's z axis and the world's Z (rad).
    pub fn tilt(&self) -> f64 {
        self.attitude.to_rotation_matrix().matrix()[(2, 2)].clamp(-1.0, 1.0).acos()
    }

    /// The integrated part of the state as one flat array (the layout of the RK4 state:
    /// position, velocity, quaternion w x y z, rates, right wing psi dpsi log10_krot psi0,
    /// left wing, bias, E_stroke, E_impedance).
    pub fn to_array(&self) -> [f64; STATE_LEN] {
        pack(self)
    }

    /// A state from [`VehicleState::to_array`]'s layout, at `time`, with no cycle history
    /// (zero mean velocity and rates).
    pub fn from_array(y: &[f64; STATE_LEN], time: f64) -> Self {
        let mut s = VehicleState {
            time,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rates: Vector3::zeros(),
            wings: [WingState::default(); 2],
            bias: 0.0,
            energy: Energy::default(),
            mean_velocity: Vector3::zeros(),
            mean_rates: Vector3::zeros(),
        };
        unpack_into(y, &mut s);
        s
    }

    /// Vehicles from the rows of `flat` (rows of [`STATE_LEN`] values, the layout of
    /// [`VehicleState::to_array`]), at time 0 with no cycle history.
    pub fn from_rows(flat: &[f64]) -> Result<Vec<Self>, Error> {
        if flat.len() % STATE_LEN != 0 {
            return Err(Error::Invalid(format!("states must have {STATE_LEN} columns, got {} values", flat.len())));
        }
        Ok(flat
            .chunks(STATE_LEN)
            .map(|row| Self::from_array(row.try_into().expect("rows of STATE_LEN"), 0.0))
            .collect())
    }

    /// Writes `states` into the rows of `flat` (the inverse of [`VehicleState::from_rows`]).
    pub fn to_rows(states: &[Self], flat: &mut [f64]) {
        for (row, s) in flat.chunks_mut(STATE_LEN).zip(states) {
            row.copy_from_slice(&s.to_array());
        }
    }

    /// Whether every number in the state is finite.
    pub fn is_finite(&self) -> bool {
        pack(self).iter().all(|x| x.is_finite())
            && self.time.is_finite()
            && self.mean_velocity.iter().chain(self.mean_rates.iter()).all(|x| x.is_finite())
    }
}

/// The spans of the flat state ([`VehicleState::to_array`]), each starting where the one
/// before ends.
pub mod state {
    use crate::fields::Span;

    /// Position of the centre of mass.
    pub const POSITION: Span =
        Span { name: "position_m", start: 0, len: 3, unit: "m", doc: "position of the centre of mass, world axes" };
    /// Velocity of the centre of mass.
    pub const VELOCITY: Span = Span {
        name: "velocity_mps",
        start: POSITION.end(),
        len: 3,
        unit: "m/s",
        doc: "velocity of the centre of mass, body axes",
    };
    /// The attitude.
    pub const ATTITUDE: Span = Span {
        name: "attitude",
        start: VELOCITY.end(),
        len: 4,
        unit: "1",
        doc: "body-to-world rotation, unit quaternion w, x, y, z",
    };
    /// The angular velocity.
    pub const RATES: Span =
        Span { name: "rates", start: ATTITUDE.end(), len: 3, unit: "rad/s", doc: "angular velocity, body axes" };
    /// The right wing's joint.
    pub const WING_R: Span = Span {
        name: "wing_r",
        start: RATES.end(),
        len: 4,
        unit: "rad, rad/s, 1, rad",
        doc: "right wing: pitch psi, its rate, filtered log10(k_rot / (N*m/rad)), filtered psi0",
    };
    /// The left wing's joint.
    pub const WING_L: Span =
        Span { name: "wing_l", start: WING_R.end(), len: 4, unit: "rad, rad/s, 1, rad", doc: "left wing, as wing_r" };
    /// The stroke bias.
    pub const BIAS: Span =
        Span { name: "bias", start: WING_L.end(), len: 1, unit: "rad", doc: "filtered stroke bias beta_phi" };
    /// The stroke energy.
    pub const ENERGY_STROKE: Span = Span {
        name: "energy_stroke_J",
        start: BIAS.end(),
        len: 1,
        unit: "J",
        doc: "stroke energy E_stroke so far (§4)",
    };
    /// The impedance energy.
    pub const ENERGY_IMPEDANCE: Span = Span {
        name: "energy_impedance_J",
        start: ENERGY_STROKE.end(),
        len: 1,
        unit: "J",
        doc: "impedance energy so far (§4)",
    };
}

/// The layout of [`VehicleState::to_array`], the integrated state (§3.3).
pub const STATE_FIELDS: [Span; 9] = [
    state::POSITION,
    state::VELOCITY,
    state::ATTITUDE,
    state::RATES,
    state::WING_R,
    state::WING_L,
    state::BIAS,
    state::ENERGY_STROKE,
    state::ENERGY_IMPEDANCE,
];

// Indices into the flat RK4 state.
const POS: usize = state::POSITION.start;
const VEL: usize = state::VELOCITY.start;
const QUAT: usize = state::ATTITUDE.start; // w, x, y, z
const OMEGA: usize = state::RATES.start;
const WING: [usize; 2] = [state::WING_R.start, state::WING_L.start]; // psi, dpsi, log10_krot, psi0
const BIAS: usize = state::BIAS.start;
const E_STROKE: usize = state::ENERGY_STROKE.start;
const E_IMP: usize = state::ENERGY_IMPEDANCE.start;
const N: usize = state::ENERGY_IMPEDANCE.end();
/// Length of [`VehicleState::to_array`].
pub const STATE_LEN: usize = N;

fn vec3(y: &[f64; N], i: usize) -> Vector3<f64> {
    Vector3::new(y[i], y[i + 1], y[i + 2])
}

fn set3(y: &mut [f64; N], i: usize, v: &Vector3<f64>) {
    y[i..i + 3].copy_from_slice(v.as_slice());
}

fn pack(s: &VehicleState) -> [f64; N] {
    let mut y = [0.0; N];
    set3(&mut y, POS, &s.position);
    set3(&mut y, VEL, &s.velocity);
    let q = s.attitude.quaternion();
    y[QUAT..QUAT + 4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
    set3(&mut y, OMEGA, &s.rates);
    for (w, &i) in s.wings.iter().zip(&WING) {
        y[i..i + 4].copy_from_slice(&[w.psi, w.dpsi, w.log10_krot, w.psi0]);
    }
    y[BIAS] = s.bias;
    y[E_STROKE] = s.energy.stroke;
    y[E_IMP] = s.energy.impedance;
    y
}

fn unpack_into(y: &[f64; N], s: &mut VehicleState) {
    s.position = vec3(y, POS);
    s.velocity = vec3(y, VEL);
    s.attitude = UnitQuaternion::new_normalize(Quaternion::new(y[QUAT], y[QUAT + 1], y[QUAT + 2], y[QUAT + 3]));
    s.rates = vec3(y, OMEGA);
    for (w, &i) in s.wings.iter_mut().zip(&WING) {
        *w = WingState { psi: y[i], dpsi: y[i + 1], log10_krot: y[i + 2], psi0: y[i + 3] };
    }
    s.bias = y[BIAS];
    s.energy = Energy { stroke: y[E_STROKE], impedance: y[E_IMP] };
}

/// Mirror image in the body's x-z plane.
fn mirror(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, v.z)
}

/// Where one wing is within the current substep segment.
#[derive(Clone, Copy, PartialEq)]
struct WingPhase {
    stroke: Stroke,
    half: Half,
    /// Time at which the current half started, from the start of the cycle (s).
    half_start: f64,
}

/// What one evaluation of the dynamics needs besides the state.
struct Context<'a> {
    p: &'a Params,
    cmd: &'a CycleCommand,
    dist: &'a Disturbance,
    phases: [WingPhase; 2],
    /// The impedance filters' targets, from `cmd`.
    targets: [FilterTarget; 2],
    /// 2 pi f_c of the 10 Hz filters (rad/s).
    omega_c: f64,
}

/// Derivative of the flat state at time `t` from the start of the cycle, without the
/// body's linear rotational damping (it is applied exactly by the integrating factor), and
/// the signed powers that count by magnitude: the stroke power tau_phi phi_dot of each
/// wing (`[RIGHT, LEFT]`), then the active-pitch readings' powers of the right wing and of
/// the left ([`crate::energy::pitch_powers`], E_psi's first). The stroke energy's own rate
/// is left at zero: the step integrates the magnitudes of these powers itself
/// ([`crate::energy::abs_simpson`], §4).
fn rates(ctx: &Context<'_>, t: f64, y: &[f64; N]) -> ([f64; N], [f64; POWERS]) {
    let p = ctx.p;
    let q_raw = Quaternion::new(y[QUAT], y[QUAT + 1], y[QUAT + 2], y[QUAT + 3]);
    let attitude = UnitQuaternion::new_normalize(q_raw);
    let rot: Rotation3<f64> = attitude.to_rotation_matrix();
    let v = vec3(y, VEL);
    let omega = vec3(y, OMEGA);
    // The stroke-bias filter (§2.1, §6): beta_dot = omega_c (u - beta), beta_ddot = -omega_c beta_dot.
    let dbias = ctx.omega_c * (ctx.cmd.bias - y[BIAS]);
    let ddbias = -ctx.omega_c * dbias;

    let mut dy = [0.0; N];
    let mut powers = [0.0; POWERS];
    let mut force = Vector3::zeros();
    let mut torque = Vector3::zeros();
    // The stroke of a wing, and the sine and cosine of its angle; computed once when both
    // wings are in the same phase (equal splits), as they are under the baselines.
    let stroke_of = |side: usize| {
        let ph = &ctx.phases[side];
        let k = ph.stroke.kinematics(ph.half, t - ph.half_start);
        let kin = StrokeKinematics { phi: y[BIAS] + k.phi, dphi: dbias + k.dphi, ddphi: ddbias + k.ddphi };
        (kin, kin.phi.sin_cos())
    };
    let right = stroke_of(RIGHT);
    let left = if ctx.phases[LEFT] == ctx.phases[RIGHT] { right } else { stroke_of(LEFT) };
    for (side, (kin, (sin_phi, cos_phi))) in [(RIGHT, right), (LEFT, left)] {
        let i = WING[side];
        let w = WingState { psi: y[i], dpsi: y[i + 1], log10_krot: y[i + 2], psi0: y[i + 3] };
        let (sin_psi, cos_psi) = w.psi.sin_cos();
        // §3.2, in this wing's own (right-wing) axes.
        let e_t = Vector3::new(cos_phi, sin_phi, 0.0);
        let e_span = Vector3::new(sin_phi, -cos_phi, 0.0);
        let e_chord = e_t * sin_psi - Vector3::z() * cos_psi;
        let cop = Vector3::new(p.u0, 0.0, p.h0 + p.z_cop()) + e_span * p.r_cop() + e_chord * p.z_cop();
        let s = ctx.phases[side].half.sign();
        let plane: PlaneForce = match p.airflow {
            Airflow::Hover => aero::hover_force_trig(p, w.psi, sin_psi, cos_psi, w.dpsi, kin.dphi, s),
            Airflow::Relative => {
                // Body motion seen from this wing's own axes.
                let (v_w, omega_w) = if side == RIGHT { (v, omega) } else { (mirror(&v), -mirror(&omega)) };
                let u_body = v_w + omega_w.cross(&cop);
                let u_t = u_body.dot(&e_t) + kin.dphi * p.r_cop();
                aero::relative_force_trig(p, sin_psi, cos_psi, w.dpsi, u_t, u_body.z, s)
            }
        };
        let r = wing_rates(p, &kin, &w, &ctx.targets[side], &plane);
        dy[i..i + 4].copy_from_slice(&[r.d.psi, r.d.dpsi, r.d.log10_krot, r.d.psi0]);
        powers[side] = r.stroke_power_signed;
        let first = pitch_channel(side, 0);
        powers[first..first + PITCH_CHANNELS].copy_from_slice(&r.pitch_powers);
        dy[E_IMP] += r.impedance_power;
        let f = e_t * plane.along_t + Vector3::z() * plane.along_z;
        let (cop, f) = if side == RIGHT { (cop, f) } else { (mirror(&cop), mirror(&f)) };
        force += f;
        torque += cop.cross(&f);
    }
    // §3.3 translation: m (v_dot + Omega x v) = F_l + F_r + m R^T (0, 0, -g) - b_v |v| v.
    let gravity = rot.inverse() * Vector3::new(0.0, 0.0, -p.m_body * p.g);
    let drag = -v * (p.b_v * v.norm());
    let external = rot.inverse() * ctx.dist.force;
    let dv = (force + gravity + drag + external) / p.m_body - omega.cross(&v);
    // §3.3 rotation: J Omega_dot + Omega x (J Omega) = p_l x F_l + p_r x F_r (- b_omega Omega, exact).
    let j = Vector3::new(p.j_roll, p.j_pitch, p.j_yaw);
    let gyro = omega.cross(&j.component_mul(&omega));
    let domega = (torque + ctx.dist.torque - gyro).component_div(&j);
    set3(&mut dy, POS, &(rot * v));
    set3(&mut dy, VEL, &dv);
    let dq = q_raw * Quaternion::from_imag(omega) * 0.5;
    dy[QUAT..QUAT + 4].copy_from_slice(&[dq.w, dq.i, dq.j, dq.k]);
    set3(&mut dy, OMEGA, &domega);
    dy[BIAS] = dbias;
    (dy, powers)
}

/// The coefficients of one ETDRK4 step of size h for the components with linear decay
/// rate lambda (L = -lambda): e^{Lh}, e^{Lh/2}, (e^{Lh/2} - 1)/L and the three weights of
/// Cox & Matthews (2002). With lambda = 0 they are those of classical RK4.
#[derive(Clone, Copy)]
struct Etd {
    e: f64,
    e_half: f64,
    q: f64,
    f1: f64,
    f2: f64,
    f3: f64,
}

impl Etd {
    fn new(lambda: f64, h: f64) -> Self {
        let z = -lambda * h;
        let q = if z == 0.0 { 0.5 * h } else { h * (0.5 * z).exp_m1() / z };
        // f_i = h g_i(z) / z^3. Near z = 0 the closed forms cancel, so sum their series there.
        let (f1, f2, f3) = if z.abs() < 1.0 {
            let (mut c1, mut c2, mut c3) = (0.0, 0.0, 0.0);
            let mut zn = 1.0; // z^n
            let mut inv_fact = [1.0 / 6.0, 0.5, 1.0, 1.0]; // 1/(n+3)!, 1/(n+2)!, 1/(n+1)!, (unused)
                                                           // At z = 0 (the undamped components) every term after the first adds exactly 0.
            let terms = if z == 0.0 { 1 } else { 24 };
            for n in 0..terms {
                let (a3, a2, a1) = (inv_fact[0], inv_fact[1], inv_fact[2]);
                // Coefficient of z^(n+3) in g1 = -4 - z + e^z (4 - 3z + z^2), g2 = 2 + z + e^z (z - 2),
                // g3 = -4 - 3z - z^2 + e^z (4 - z); m = n + 3.
                c1 += zn * (4.0 * a3 - 3.0 * a2 + a1);
                c2 += zn * (a2 - 2.0 * a3);
                c3 += zn * (4.0 * a3 - a2);
                zn *= z;
                let m = f64::from(n + 4);
                inv_fact = [a3 / m, a3, a2, 0.0];
            }
            (h * c1, h * c2, h * c3)
        } else {
            let ez = z.exp();
            let z3 = z * z * z;
            (
                h * (-4.0 - z + ez * (4.0 - 3.0 * z + z * z)) / z3,
                h * (2.0 + z + ez * (z - 2.0)) / z3,
                h * (-4.0 - 3.0 * z - z * z + ez * (4.0 - z)) / z3,
            )
        };
        Etd { e: z.exp(), e_half: (0.5 * z).exp(), q, f1, f2, f3 }
    }
}

/// One exponential-time-differencing RK4 step (ETDRK4, Cox & Matthews 2002): the
/// components OMEGA..OMEGA+3 have their linear damping -lambda Omega integrated exactly,
/// with the forcing weighted by the matching phi-functions; every other component has
/// lambda = 0, for which the step is classical RK4. Unlike the Lawson (integrating-factor)
/// form, it stays accurate in the stiff, forced limit, where Omega_z follows the yaw torque
/// within 38 us.
///
/// Returns the step's readings of the active-pitch comparison energy (§4, E_psi's first),
/// which are not part of the state (see [`pitch_energy`]).
fn etd_rk4_step(ctx: &Context<'_>, y: &mut [f64; N], t: f64, h: f64, etd: &[Etd; N]) -> PitchReadings {
    let (nu, pu) = rates(ctx, t, y);
    let mut a = [0.0; N];
    for i in 0..N {
        a[i] = etd[i].e_half * y[i] + etd[i].q * nu[i];
    }
    let (na, pa) = rates(ctx, t + 0.5 * h, &a);
    let mut b = [0.0; N];
    for i in 0..N {
        b[i] = etd[i].e_half * y[i] + etd[i].q * na[i];
    }
    let (nb, pb) = rates(ctx, t + 0.5 * h, &b);
    let mut c = [0.0; N];
    for i in 0..N {
        c[i] = etd[i].e_half * a[i] + etd[i].q * (2.0 * nb[i] - nu[i]);
    }
    let (nc, pc) = rates(ctx, t + h, &c);
    for i in 0..N {
        let k = &etd[i];
        y[i] = k.e * y[i] + k.f1 * nu[i] + 2.0 * k.f2 * (na[i] + nb[i]) + k.f3 * nc[i];
    }
    // §4: the stroke power counts by magnitude, integrated across its sign changes.
    let by_magnitude = |k: usize| h * abs_simpson(pu[k], 0.5 * (pa[k] + pb[k]), pc[k]);
    for side in [RIGHT, LEFT] {
        y[E_STROKE] += by_magnitude(side);
    }
    // Keep the attitude a unit quaternion.
    let norm = y[QUAT..QUAT + 4].iter().map(|x| x * x).sum::<f64>().sqrt();
    y[QUAT..QUAT + 4].iter_mut().for_each(|x| *x /= norm);
    // §4, E_psi and its readings: each channel by magnitude, the same way, and the spring's
    // signed too (RK4's own weights).
    let abs = std::array::from_fn(|c| by_magnitude(pitch_channel(RIGHT, c)) + by_magnitude(pitch_channel(LEFT, c)));
    let signed = |k: usize| h * (pu[k] + 2.0 * (pa[k] + pb[k]) + pc[k]) / 6.0;
    PitchReadings::from_integrals(abs, signed(pitch_channel(RIGHT, 0)) + signed(pitch_channel(LEFT, 0)))
}

/// The powers [`rates`] returns: the stroke power of each wing, then the pitch channels of
/// each.
const POWERS: usize = 2 + 2 * PITCH_CHANNELS;

/// Where channel `c` of wing `side`'s pitch powers sits among [`rates`]'s powers.
const fn pitch_channel(side: usize, c: usize) -> usize {
    2 + side * PITCH_CHANNELS + c
}

/// Advances `state` by one stroke cycle of `cmd` (period 2 pi / omega), under `dist`.
///
/// Takes the fast path (the lane kernel, one lane), which agrees with [`step_cycle_plain`]
/// within 1e-12 relative (tested). The command is validated; `p` is assumed valid.
pub fn step_cycle(p: &Params, state: &mut VehicleState, cmd: &CycleCommand, dist: &Disturbance) -> Result<(), Error> {
    step_each(p, std::slice::from_mut(state), std::slice::from_ref(cmd), std::slice::from_ref(dist))
}

/// [`step_cycle`] by the reference implementation, for every case: nalgebra and libm, one
/// vehicle at a time.
///
/// The cycle is cut at both wings' reversals (0, delta_r T, delta_l T, T) and each piece
/// into substeps in proportion to its length, `p.substeps_per_cycle` in all (at least one
/// per piece). The command is validated; `p` is assumed valid.
pub fn step_cycle_plain(
    p: &Params,
    state: &mut VehicleState,
    cmd: &CycleCommand,
    dist: &Disturbance,
) -> Result<(), Error> {
    integrate_plain(p, state, cmd, dist, None).map(|_| ())
}

/// How much of a cycle of `cmd` a vehicle at `time` flies before `until`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CyclePart {
    /// None: it is at `until` already.
    Done,
    /// A whole cycle.
    Whole,
    /// This fraction of one (in (0, 1)), to end on `until` ([`step_part_of_cycle`]).
    Part(f64),
}

/// Times within this fraction of a nominal cycle count as equal, so that rounding in an
/// accumulated clock neither adds a cycle nor leaves a sliver of one.
const TIME_SLACK: f64 = 1e-6;

/// Whether a vehicle at `time` has reached `until` (s), to rounding.
pub fn reached(p: &Params, time: f64, until: f64) -> bool {
    until - time <= TIME_SLACK * 2.0 * PI / p.stroke_omega
}

impl CyclePart {
    /// What of a cycle of `cmd` fits between `time` and `until` (s), for the vehicle `p`.
    /// The flights and the environments end on their durations through this.
    pub fn until(p: &Params, cmd: &CycleCommand, time: f64, until: f64) -> Self {
        let slack = TIME_SLACK * 2.0 * PI / p.stroke_omega;
        let (remaining, period) = (until - time, 2.0 * PI / cmd.omega);
        if reached(p, time, until) {
            CyclePart::Done
        } else if remaining < period - slack {
            CyclePart::Part(remaining / period)
        } else {
            CyclePart::Whole
        }
    }
}

/// The first `fraction` (in (0, 1]) of a cycle of `cmd`, by the plain stepper: the cycle's
/// substeps up to that instant, the one they straddle shortened to end on it. For a flight
/// that must end on its duration rather than on a cycle's end (`flight::fly_from`). The
/// state then stands mid-cycle: its time, position and energy are right, but a new cycle
/// must not start from it (the stroke would restart at phase 0). Its mean velocity and
/// rates are over the part flown. `fraction = 1` is [`step_cycle_plain`], bit for bit.
pub fn step_part_of_cycle(
    p: &Params,
    state: &mut VehicleState,
    cmd: &CycleCommand,
    dist: &Disturbance,
    fraction: f64,
) -> Result<(), Error> {
    check_field("fraction", fraction, Range::Closed(f64::MIN_POSITIVE, 1.0), "1")?;
    integrate_plain(p, state, cmd, dist, Some(fraction)).map(|_| ())
}

/// E_psi (§4), J: what an active pitch actuator in place of both springs would spend on the
/// first `fraction` (in (0, 1]) of the cycle that `state` flies under `cmd` and `dist`,
/// moving the wings through the pitch profiles their springs give them (thesis §6.4).
///
/// The cycle is integrated by the plain stepper on a copy of `state`, which is left as it
/// is, and tau_psi psi_dot ([`crate::energy::pitch_power_signed`]) is integrated by
/// magnitude alongside, as the stroke power is. E_psi is a comparison, not a cost of
/// anything that flies, so it is kept out of the state and of the lane kernel that every
/// environment step takes: the flights compute it beside their cycles (`flight::fly_from`).
pub fn pitch_energy(
    p: &Params,
    state: &VehicleState,
    cmd: &CycleCommand,
    dist: &Disturbance,
    fraction: f64,
) -> Result<f64, Error> {
    Ok(pitch_readings(p, state, cmd, dist, fraction)?.spring_J)
}

/// Every reading of the active-pitch energy ([`PitchReadings`], §4) over the same part of
/// the same cycle as [`pitch_energy`], whose E_psi is its `spring_J`.
pub fn pitch_readings(
    p: &Params,
    state: &VehicleState,
    cmd: &CycleCommand,
    dist: &Disturbance,
    fraction: f64,
) -> Result<PitchReadings, Error> {
    check_field("fraction", fraction, Range::Closed(f64::MIN_POSITIVE, 1.0), "1")?;
    integrate_plain(p, &mut state.clone(), cmd, dist, Some(fraction))
}

/// One piece of a stroke cycle, between two of the instants where a wing reverses.
#[derive(Clone, Copy)]
struct Piece {
    /// Its start, from the start of the cycle (s).
    t0: f64,
    /// Its substeps, and their length (s).
    n: u32,
    h: f64,
    /// Where each wing is during it.
    phases: [WingPhase; 2],
}

/// How a cycle of `cmd` is integrated (§2.5): cut at both wings' reversals (0, delta_r T,
/// delta_l T, T) so that no substep straddles one, and each piece into substeps in
/// proportion to its length, `p.substeps_per_cycle` in all (at least one per piece).
#[derive(Clone, Copy)]
struct CyclePlan {
    /// The cycle's period, and where the plan stops (the period, or less for a part of
    /// the cycle: [`CyclePlan::until`]) (s).
    period: f64,
    stop: f64,
    /// The pieces in order (`len` of them): three, or two when the splits are equal, and
    /// one more when a part of the cycle ends inside a substep.
    pieces: [Piece; 4],
    len: usize,
}

impl CyclePlan {
    fn new(p: &Params, cmd: &CycleCommand) -> Self {
        let strokes =
            [0, 1].map(|i| Stroke { amplitude: p.stroke_amplitude, omega: cmd.omega, split: cmd.split[i], bias: 0.0 });
        let period = strokes[0].period();
        let reversals = [0, 1].map(|i| strokes[i].half_duration(Half::Back));
        let mut cuts = [0.0, reversals[0].min(reversals[1]), reversals[0].max(reversals[1]), period];
        cuts.sort_by(f64::total_cmp);
        let substeps = f64::from(p.substeps_per_cycle);
        let first = Piece {
            t0: 0.0,
            n: 0,
            h: 0.0,
            phases: [WingPhase { stroke: strokes[0], half: Half::Back, half_start: 0.0 }; 2],
        };
        let mut plan = CyclePlan { period, stop: period, pieces: [first; 4], len: 0 };
        for seg in cuts.windows(2) {
            let (t0, t1) = (seg[0], seg[1]);
            if t1 <= t0 {
                continue;
            }
            let phases = [0, 1].map(|i| {
                let back = t1 <= reversals[i];
                WingPhase {
                    stroke: strokes[i],
                    half: if back { Half::Back } else { Half::Fore },
                    half_start: if back { 0.0 } else { reversals[i] },
                }
            });
            let n = ((substeps * (t1 - t0) / period).round() as u32).max(1);
            plan.pieces[plan.len] = Piece { t0, n, h: (t1 - t0) / f64::from(n), phases };
            plan.len += 1;
        }
        plan
    }

    /// The plan of the cycle's first `stop` seconds (`stop` in (0, period)): its substeps up
    /// to that instant, the one they straddle shortened to end on it (a piece of its own).
    fn until(self, stop: f64) -> Self {
        let mut part = CyclePlan { stop, len: 0, ..self };
        for piece in self.pieces() {
            for j in 0..piece.n {
                let t = piece.t0 + f64::from(j) * piece.h;
                if t + piece.h > stop {
                    if j > 0 {
                        part.pieces[part.len] = Piece { n: j, ..*piece };
                        part.len += 1;
                    }
                    if stop > t {
                        part.pieces[part.len] = Piece { t0: t, n: 1, h: stop - t, ..*piece };
                        part.len += 1;
                    }
                    return part;
                }
            }
            part.pieces[part.len] = *piece;
            part.len += 1;
        }
        part
    }

    fn pieces(&self) -> &[Piece] {
        &self.pieces[..self.len]
    }

    /// Substeps in the whole cycle.
    fn substeps(&self) -> u32 {
        self.pieces().iter().map(|piece| piece.n).sum()
    }
}

/// The ETDRK4 coefficients of a substep of `h` for every component of the state.
fn etd_coefficients(p: &Params, h: f64) -> [Etd; N] {
    let mut etd = [Etd::new(0.0, h); N];
    for (a, j) in [p.j_roll, p.j_pitch, p.j_yaw].into_iter().enumerate() {
        etd[OMEGA + a] = Etd::new(p.b_omega / j, h);
    }
    etd
}

/// The plain stepper over a cycle of `cmd`, or its first `fraction`: advances `state`, and
/// returns the active-pitch readings of what it flew ([`pitch_readings`]).
fn integrate_plain(
    p: &Params,
    state: &mut VehicleState,
    cmd: &CycleCommand,
    dist: &Disturbance,
    fraction: Option<f64>,
) -> Result<PitchReadings, Error> {
    cmd.validate()?;
    let mut plan = CyclePlan::new(p, cmd);
    // A whole cycle takes the plan untouched.
    if let Some(f) = fraction.filter(|&f| f < 1.0) {
        plan = plan.until(f * plan.period);
    }
    let mut y = pack(state);
    let targets = cmd.impedance.each_ref().map(FilterTarget::from);
    let mut readings = PitchReadings::default();
    for piece in plan.pieces() {
        let ctx = Context { p, cmd, dist, phases: piece.phases, targets, omega_c: 2.0 * PI * p.impedance_filter_hz };
        let (h, etd) = (piece.h, etd_coefficients(p, piece.h));
        for j in 0..piece.n {
            readings = readings.add(&etd_rk4_step(&ctx, &mut y, piece.t0 + f64::from(j) * h, h, &etd));
        }
    }
    finish_cycle(state, &y, plan.stop);
    Ok(readings)
}

/// Ends a cycle of `period`: `state` takes the integrated `y`, its time advances, and the
/// cycle's mean velocity and rates are recorded.
fn finish_cycle(state: &mut VehicleState, y: &[f64; N], period: f64) {
    let (position, attitude) = (state.position, state.attitude);
    unpack_into(y, state);
    state.time += period;
    state.mean_velocity = (state.position - position) / period;
    state.mean_rates = (attitude.inverse() * state.attitude).scaled_axis() / period;
}

/// Steps each of `states` by one cycle of its own command and disturbance, on this thread.
///
/// The vehicles go through the lane path eight neighbours at a time (a last group of fewer
/// than three one vehicle at a time). A vehicle's numbers do not depend on its neighbours.
/// All commands are validated before any vehicle moves.
pub fn step_each(
    p: &Params,
    states: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
) -> Result<(), Error> {
    step_each_part(p, states, cmds, dists, &vec![1.0; states.len()])
}

/// [`step_each`], each vehicle for its own `fractions[i]` (in (0, 1]) of its cycle, as
/// [`step_part_of_cycle`] does it by the plain stepper: the RL batch, whose episodes end
/// on their durations, mid-cycle where the stroke frequency does not divide them.
pub fn step_each_part(
    p: &Params,
    states: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
    fractions: &[f64],
) -> Result<(), Error> {
    step_each_model(&vec![p; states.len()], states, cmds, dists, fractions)
}

/// [`step_each_part`], each vehicle on its own model `models[i]` (an environment's
/// randomised vehicles), still eight at a time on the lane path. The models must share
/// their airflow (§3.4), which selects the kernel's variant.
pub fn step_each_model(
    models: &[&Params],
    states: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
    fractions: &[f64],
) -> Result<(), Error> {
    let n = states.len();
    if models.len() != n || cmds.len() != n || dists.len() != n || fractions.len() != n {
        return Err(Error::Invalid(format!(
            "step_each needs one model, one command, one disturbance and one fraction per vehicle: {n} states, {} models, {} commands, {} disturbances, {} fractions",
            models.len(),
            cmds.len(),
            dists.len(),
            fractions.len()
        )));
    }
    if let Some(p) = models.iter().find(|p| p.airflow != models[0].airflow) {
        return Err(Error::Invalid(format!(
            "the vehicles of one step must share their airflow: {:?} and {:?}",
            models[0].airflow, p.airflow
        )));
    }
    cmds.iter().try_for_each(CycleCommand::validate)?;
    for &f in fractions {
        check_field("fraction", f, Range::Closed(f64::MIN_POSITIVE, 1.0), "1")?;
    }
    // Runs of up to eight neighbours step together; a short run, one vehicle at a time.
    let l = lanes::LANES;
    let chunks = models.chunks(l).zip(cmds.chunks(l)).zip(dists.chunks(l)).zip(fractions.chunks(l));
    for (group, (((models, cmds), dists), fractions)) in states.chunks_mut(l).zip(chunks) {
        if group.len() >= lanes::MIN_GROUP {
            lanes::step_group::<{ lanes::LANES }>(models, group, cmds, dists, fractions);
        } else {
            for j in 0..group.len() {
                let one = j..=j;
                let (m, c, d, f) = (&models[one.clone()], &cmds[one.clone()], &dists[one.clone()], &fractions[one]);
                lanes::step_group::<1>(m, &mut group[j..=j], c, d, f);
            }
        }
    }
    Ok(())
}

/// Which implementation [`step_batch`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stepper {
    /// [`step_each`]: the lane path, eight vehicles at a time.
    Lanes,
    /// [`step_cycle_plain`], one vehicle after another: the reference for the lane path.
    Plain,
}

/// Steps every state by `cycles` stroke cycles of the one command `cmd`, with no
/// disturbance, over `threads` threads (0: all cores). Each vehicle is independent, and on
/// the lane path its arithmetic does not depend on its group, so the result is the same
/// bits for any thread count and batch size (tested).
pub fn step_batch(
    p: &Params,
    states: &mut [VehicleState],
    cmd: &CycleCommand,
    cycles: u32,
    threads: usize,
    stepper: Stepper,
) -> Result<(), Error> {
    p.validate()?;
    cmd.validate()?;
    let (cmds, dists) = ([*cmd; lanes::LANES], [Disturbance::default(); lanes::LANES]);
    // Threads take whole lane groups.
    let results = map_parts(states, threads, lanes::LANES, |part: &mut [VehicleState]| -> Result<(), Error> {
        for group in part.chunks_mut(lanes::LANES) {
            let n = group.len();
            for _ in 0..cycles {
                match stepper {
                    Stepper::Lanes => step_each(p, group, &cmds[..n], &dists[..n])?,
                    Stepper::Plain => group.iter_mut().try_for_each(|s| step_cycle_plain(p, s, cmd, &dists[0]))?,
                }
            }
        }
        Ok(())
    });
    results.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trim::trim;

    fn hover_cmd(p: &Params, k: f64) -> CycleCommand {
        CycleCommand::symmetric(k, 0.0, p.stroke_omega, 0.5, 0.0)
    }

    #[test]
    fn a_part_of_a_cycle_ends_on_its_instant_and_a_whole_one_is_the_plain_step() {
        let p = Params::default();
        let k = crate::trim::trim(&p).unwrap().k_op;
        let start = VehicleState::hover_start(&p).unwrap();
        let mut cmd = CycleCommand::symmetric(k, 0.1, 1.1 * p.stroke_omega, 0.45, 0.02);
        cmd.split[LEFT] = 0.55;
        let d = Disturbance::default();
        let (mut whole, mut plain) = (start.clone(), start.clone());
        step_part_of_cycle(&p, &mut whole, &cmd, &d, 1.0).unwrap();
        step_cycle_plain(&p, &mut plain, &cmd, &d).unwrap();
        assert_eq!(whole, plain);
        let period = 2.0 * PI / cmd.omega;
        let mut last_energy = start.energy.total();
        for f in [0.1, 0.37, 0.5, 0.8, 0.999] {
            let mut s = start.clone();
            step_part_of_cycle(&p, &mut s, &cmd, &d, f).unwrap();
            assert!((s.time - f * period).abs() < 1e-15, "{f}");
            assert!(s.energy.total() > last_energy, "energy grows along the cycle");
            last_energy = s.energy.total();
        }
        assert!(last_energy < plain.energy.total());
        let err = step_part_of_cycle(&p, &mut start.clone(), &cmd, &d, 1.5).unwrap_err().to_string();
        assert!(err.contains("fraction = 1.5"), "{err}");
    }

    #[test]
    fn a_vehicle_whose_hover_cycle_diverges_has_no_hover_start_rather_than_a_nan_one() {
        // Found by the Python fuzzing (tests/fuzz/targets.py, hover-start-nan): b_omega =
        // 9e307 (allowed: [0, inf)) gave NaN start velocities with no error.
        let p = Params { b_omega: 9e307, ..Params::default() };
        let e = VehicleState::hover_start(&p).unwrap_err();
        assert!(matches!(e, Error::NoSolution(_)) && e.to_string().contains("no hover start"), "{e}");
        assert!(VehicleState::hover_start(&Params::default()).unwrap().is_finite());
    }

    #[test]
    fn the_state_layout_tiles_the_flat_state() {
        assert!(crate::fields::tiles(&STATE_FIELDS, STATE_LEN));
    }

    #[test]
    fn state_round_trips_through_json_exactly() {
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let mut s = VehicleState::hovering(&p, k).unwrap();
        step_cycle(&p, &mut s, &hover_cmd(&p, k), &Disturbance::default()).unwrap();
        let text = serde_json::to_string(&s).unwrap();
        let back: VehicleState = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn equal_commands_keep_the_flight_in_the_sagittal_plane_exactly() {
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let mut s = VehicleState::hovering(&p, k).unwrap();
        let cmd = CycleCommand::symmetric(k * 0.9, 0.1, p.stroke_omega, 0.45, 0.05);
        for _ in 0..25 {
            step_cycle(&p, &mut s, &cmd, &Disturbance::default()).unwrap();
        }
        let [roll, _, yaw] = s.roll_pitch_yaw();
        assert_eq!((s.position.y, s.velocity.y, roll, yaw, s.rates.x, s.rates.z), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
        assert!(s.position.z.abs() > 1e-3, "the vehicle did move");
    }

    #[test]
    fn etd_rk4_converges_under_an_asymmetric_disturbance() {
        // A yaw and roll torque and unequal wings: the stiff yaw mode is excited. The
        // default step must agree with a ten times finer one.
        let run = |substeps: u32, airflow: Airflow| {
            let p = Params { substeps_per_cycle: substeps, airflow, ..Params::default() };
            let k = trim(&p).unwrap().k_op;
            let mut s = VehicleState::hovering(&p, k).unwrap();
            let mut cmd = hover_cmd(&p, k);
            cmd.impedance[LEFT].psi0 = 0.05;
            cmd.split[RIGHT] = 0.47;
            let dist = Disturbance { force: Vector3::new(0.0, 1e-3, 0.0), torque: Vector3::new(2e-6, 0.0, 1e-6) };
            for _ in 0..10 {
                step_cycle(&p, &mut s, &cmd, &dist).unwrap();
            }
            s
        };
        for airflow in [Airflow::Hover, Airflow::Relative] {
            let (coarse, fine) = (run(160, airflow), run(1600, airflow));
            assert!(coarse.is_finite());
            assert!(fine.rates.z.abs() > 1e-3, "yaw was excited");
            assert!((coarse.position - fine.position).norm() < 5e-6, "{airflow:?}: within 5 um after 10 cycles");
            let (a, b) = (coarse.roll_pitch_yaw(), fine.roll_pitch_yaw());
            let tol = if airflow == Airflow::Hover { 1e-3 } else { 5e-3 };
            for axis in 0..3 {
                assert!((a[axis] - b[axis]).abs() < tol * b[axis].abs(), "{airflow:?} {a:?} {b:?}");
            }
            if airflow == Airflow::Hover {
                // The instantaneous rates too. (With relative airflow the sign s flips off
                // the grid near the reversals, and the yaw rate there converges slowly.)
                assert!((coarse.rates - fine.rates).norm() < 1e-4 * fine.rates.norm());
                assert!((coarse.rates.z - fine.rates.z).abs() < 2e-3 * fine.rates.z.abs());
            }
        }
    }

    #[test]
    fn relative_airflow_reduces_to_hover_airflow_with_the_body_at_rest() {
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let mut s = VehicleState::hovering(&p, k).unwrap();
        s.wings[LEFT].psi = 0.3; // the wings need not be alike
        (s.velocity, s.rates) = (Vector3::zeros(), Vector3::zeros()); // the body at rest
        let y = pack(&s);
        let cmd = CycleCommand::symmetric(k, 0.1, p.stroke_omega, 0.45, 0.05);
        let stroke = Stroke { amplitude: p.stroke_amplitude, omega: cmd.omega, split: 0.45, bias: 0.0 };
        let phases = [WingPhase { stroke, half: Half::Back, half_start: 0.0 }; 2];
        let dist = Disturbance::default();
        let eval = |airflow| {
            let p = Params { airflow, ..p.clone() };
            let targets = cmd.impedance.each_ref().map(FilterTarget::from);
            let ctx =
                Context { p: &p, cmd: &cmd, dist: &dist, phases, targets, omega_c: 2.0 * PI * p.impedance_filter_hz };
            rates(&ctx, 0.004, &y)
        };
        let (hover, relative) = (eval(Airflow::Hover), eval(Airflow::Relative));
        for (a, b) in hover.0.iter().chain(&hover.1).zip(relative.0.iter().chain(&relative.1)) {
            assert!((a - b).abs() <= 1e-9 * a.abs().max(1e-3), "{a} {b}");
        }
    }

    #[test]
    fn the_active_pitch_energy_is_the_total_variation_of_the_springs_energy() {
        // By hand (§4): with k_rot and psi0 held, tau_psi psi_dot = -d/dt [k (psi - psi0)^2 / 2],
        // so E_psi = the integral of |dU/dt| is the total variation of the spring's energy U
        // over the cycle. Sampled at 560 instants of a hover cycle (each reached by its own
        // part-cycle integration), U's variation is E_psi to the sampling's O(1/n^2).
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let (s, cmd, dist) = (VehicleState::hovering(&p, k).unwrap(), hover_cmd(&p, k), Disturbance::default());
        let e_psi = pitch_energy(&p, &s, &cmd, &dist, 1.0).unwrap();
        let spring_energy = |w: &WingState| 0.5 * k * (w.psi - w.psi0) * (w.psi - w.psi0);
        let n = 560;
        let mut u = vec![s.wings.map(|w| spring_energy(&w))];
        for i in 1..=n {
            let mut part = s.clone();
            step_part_of_cycle(&p, &mut part, &cmd, &dist, f64::from(i) / f64::from(n)).unwrap();
            u.push(part.wings.map(|w| spring_energy(&w)));
        }
        let variation: f64 = u.windows(2).map(|d| (d[1][0] - d[0][0]).abs() + (d[1][1] - d[0][1]).abs()).sum();
        assert!(e_psi > 0.0 && (variation / e_psi - 1.0).abs() < 1e-4, "E_psi {e_psi} J, variation {variation} J");
        // The state is left as it was, and the stroke energy does not take E_psi in.
        let mut stepped = s.clone();
        step_cycle_plain(&p, &mut stepped, &cmd, &dist).unwrap();
        assert_eq!(stepped.energy.total(), stepped.energy.stroke + stepped.energy.impedance);
        assert!(
            e_psi < 0.05 * (stepped.energy.stroke - s.energy.stroke),
            "the spring's work is a small part of the stroke's"
        );
    }

    #[test]
    fn the_active_pitch_energy_converges_with_the_substeps() {
        // Integrated by magnitude like the stroke energy, it converges as fast: 70 substeps
        // a cycle agree with 1400 within 1e-4.
        let energy = |n: u32| {
            let p = Params { substeps_per_cycle: n, ..Params::default() };
            let k = trim(&p).unwrap().k_op;
            let s = VehicleState::hovering(&p, k).unwrap();
            pitch_energy(&p, &s, &hover_cmd(&p, k), &Disturbance::default(), 1.0).unwrap()
        };
        let (coarse, fine) = (energy(Params::default().substeps_per_cycle), energy(1400));
        assert!((coarse / fine - 1.0).abs() < 1e-4, "{coarse} {fine}");
    }

    #[test]
    fn the_hovering_start_is_on_the_periodic_orbit() {
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let mut s = VehicleState::hovering(&p, k).unwrap();
        step_cycle(&p, &mut s, &hover_cmd(&p, k), &Disturbance::default()).unwrap();
        // One cycle later the vehicle is back where it started, although the flapping
        // shook it by millimetres and 0.4 m/s within the cycle.
        assert!(s.position.norm() < 1e-5, "{}", s.position);
        for _ in 0..4 {
            step_cycle(&p, &mut s, &hover_cmd(&p, k), &Disturbance::default()).unwrap();
        }
        // Open loop, the free body is not exactly trimmed (k_op is the body-fixed trim):
        // it drifts slowly, which the controllers correct.
        assert!(s.position.norm() < 1e-2, "{}", s.position);
        assert!(s.energy.stroke > 0.0 && s.energy.impedance >= 0.0);
    }

    #[test]
    fn bad_cycle_commands_are_refused() {
        let p = Params::default();
        let mut s = VehicleState::hovering(&p, 4e-3).unwrap();
        let mut cmd = hover_cmd(&p, 4e-3);
        cmd.split[LEFT] = 1.0;
        assert!(step_cycle(&p, &mut s, &cmd, &Disturbance::default()).unwrap_err().to_string().contains("split"));
    }
}
