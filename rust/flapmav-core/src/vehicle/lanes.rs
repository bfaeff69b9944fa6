//! The fast vehicle step: [`super::step_cycle_plain`]'s arithmetic for `L` vehicles at a
//! time (eight in a batch, one alone).
//!
//! Same equations, same integrator, same cuts of the cycle, in structure-of-arrays form:
//! every quantity is an array over the lanes and every operation a branch-free loop over
//! them, with polynomial sine, cosine and exp kernels (fdlibm's, with Cody-Waite range
//! reduction) in place of libm calls, so that the compiler vectorises the whole derivative.
//! The stroke kinematics, which depend only on time, are evaluated once per stage for all
//! lanes. On x86-64 CPUs with AVX-512 the step is compiled a second time for them and
//! chosen at run time; elsewhere the portable build runs.
//!
//! Each lane has its own model (an environment's randomised vehicles), its own command
//! (impedance, bias, stroke frequency and each wing's split) and disturbance, and follows its
//! own cut of the cycle. When the lanes of a group share the stroke timing (the impedance
//! actuation, on models of one stroke amplitude), the stroke kinematics are evaluated once
//! for all of them; when the wings of every lane share it, one stroke angle serves both. Hover and
//! relative airflow (§3.4) both run here. Each variant is compiled on its own. Tests hold the
//! kernel to the plain path within 1e-12, and a vehicle to the same bits whatever its group.

// The kernel constants are fdlibm's, digit for digit.
#![allow(clippy::excessive_precision)]
// Loops over lanes index several arrays by the lane: the form that vectorises.
#![allow(clippy::needless_range_loop)]

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_2_PI, LN_10, PI};

use super::{
    CycleCommand, CyclePlan, Disturbance, Etd, Piece, VehicleState, BIAS, E_IMP, E_STROKE, LEFT, N, OMEGA, POS, QUAT,
    RIGHT, VEL, WING,
};
use crate::energy::abs_simpson;
use crate::params::{Airflow, Params};
use crate::simd::Build;
use crate::stroke::HalfStroke;
use crate::wing::FilterTarget;

/// Vehicles per lane group.
pub const LANES: usize = 8;
/// The smallest group worth a lane step: below it, vehicles go one at a time.
pub const MIN_GROUP: usize = 3;
/// Floating-point operations per vehicle and substep of the lane kernel in its default
/// variant (shared stroke timing, equal splits, hover airflow), counted by hand from the
/// code below (a fused multiply-add counts two; abs, round, floor, comparisons and
/// selections count none):
///
/// - one evaluation of the derivative, 517: attitude (quaternion norm and rotation matrix)
///   52, stroke and bias filter 7, sin_cos(phi) 42, two sin_cos(psi) 84, two exp 66 and
///   two products by k_rot_gain 2 (k_rot),
///   the two wings' forces, pitch, filters, torques and powers 2 x 75, the sums 8, the body
///   (drag, gravity, disturbance, Euler, kinematics) 106;
/// - four evaluations, the ETDRK4 combinations of the 24 state components (20 each) and the
///   quaternion normalisation (12): 4 x 517 + 480 + 12 = 2560.
///
/// The stroke kinematics (two sine-cosine pairs and some 16 operations per substep) are
/// shared by the lanes of a group and not counted.
pub const FLOP_PER_SUBSTEP: u32 = 2560;
/// Sine-cosine pairs per vehicle and substep: three per evaluation (phi and both psi).
pub const SIN_COS_PER_SUBSTEP: u32 = 12;
/// Exponentials per vehicle and substep: two per evaluation (both wings' k_rot).
pub const EXP_PER_SUBSTEP: u32 = 8;

/// The state of `L` vehicles: component by component, lane by lane.
type State<const L: usize> = [[f64; L]; N];

// fdlibm's kernel polynomials for sin and cos on [-pi/4, pi/4], and pi/2 in two parts.
const S: [f64; 6] = [
    -1.666_666_666_666_663_24e-1,
    8.333_333_333_322_489_46e-3,
    -1.984_126_982_985_794_93e-4,
    2.755_731_370_707_006_77e-6,
    -2.505_076_025_340_686_34e-8,
    1.589_690_995_211_550_10e-10,
];
const C: [f64; 6] = [
    4.166_666_666_666_660_19e-2,
    -1.388_888_888_887_410_96e-3,
    2.480_158_728_947_672_94e-5,
    -2.755_731_435_139_066_33e-7,
    2.087_572_321_298_174_83e-9,
    -1.135_964_755_778_819_48e-11,
];
const PIO2_1: f64 = 1.570_796_326_734_125_61;
const PIO2_1T: f64 = 6.077_100_506_506_192_25e-11;

/// a * b + c: fused (one rounding) in the builds for CPUs with FMA, two roundings in the
/// portable build, where a software fma would be slow.
#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The polynomial c[0] + x c[1] + x^2 c[2] + ..., by Horner's rule.
#[inline(always)]
fn horner<const FMA: bool, const K: usize>(x: f64, c: &[f64; K]) -> f64 {
    let mut acc = c[K - 1];
    for i in (0..K - 1).rev() {
        acc = madd::<FMA>(acc, x, c[i]);
    }
    acc
}

/// sin and cos, branch-free (accurate for |x| well below 1e6).
#[inline(always)]
fn sin_cos<const FMA: bool>(x: f64) -> (f64, f64) {
    let k = (x * FRAC_2_PI).round();
    let r = madd::<FMA>(-k, PIO2_1T, madd::<FMA>(-k, PIO2_1, x));
    let z = r * r;
    let sr = madd::<FMA>(r * z, horner::<FMA, 6>(z, &S), r);
    let w = z * z * horner::<FMA, 6>(z, &C);
    let hz = 0.5 * z;
    let one_minus = 1.0 - hz;
    let cr = one_minus + (((1.0 - one_minus) - hz) + w);
    let q = k - 4.0 * (k * 0.25).floor(); // the quadrant, 0 to 3
    let odd = q == 1.0 || q == 3.0;
    let (s, c) = if odd { (cr, sr) } else { (sr, cr) };
    let s_sign = if q >= 2.0 { -1.0 } else { 1.0 };
    let c_sign = if q == 1.0 || q == 2.0 { -1.0 } else { 1.0 };
    (s * s_sign, c * c_sign)
}

/// e^x for x in about [-700, 700]: 2^k e^r, |r| <= ln2 / 2, degree-13 Taylor polynomial.
#[inline(always)]
fn exp<const FMA: bool>(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238_16e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_70e-10;
    const INV_FACT: [f64; 14] = [
        1.0,
        1.0,
        0.5,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let k = (x * std::f64::consts::LOG2_E).round();
    let r = madd::<FMA>(-k, LN2_LO, madd::<FMA>(-k, LN2_HI, x));
    horner::<FMA, 14>(r, &INV_FACT) * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

/// The constants of the evaluations, lane by lane: each vehicle's parameters that the
/// equations use, with the divisions turned into products once. The lanes of a group may
/// fly different vehicles (an environment's randomised models); mostly they fly one.
struct Ctx<const L: usize> {
    omega_c: [f64; L],
    /// rho S1 R^4 (kg*m): F_N,t = this C_N phi_dot^2.
    q_t: [f64; L],
    /// c_rot rho S2 R^4 (kg*m): F_N,rot = this alpha_dot |phi_dot|.
    q_rot: [f64; L],
    r_cop: [f64; L],
    inv_r_cop: [f64; L],
    z_cop: [f64; L],
    u0: [f64; L],
    h0: [f64; L],
    b_psi: [f64; L],
    inv_j_psi: [f64; L],
    j_phi: [f64; L],
    b_phi: [f64; L],
    inv_8_a2r6: [f64; L],
    mg: [f64; L],
    b_v: [f64; L],
    inv_m: [f64; L],
    j: [[f64; 3]; L],
    inv_j: [[f64; 3]; L],
    /// The spring's true stiffness over the commanded (filtered) one, k_rot_gain (§2.4).
    k_gain: [f64; L],
}

/// R_w^4 (m^4).
fn span4(p: &Params) -> f64 {
    p.wing_span * p.wing_span * p.wing_span * p.wing_span
}

impl<const L: usize> Ctx<L> {
    /// Lane `l` flies `models[lane(l)]`.
    fn new(models: &[&Params], lane: impl Fn(usize) -> usize) -> Self {
        let each = |f: &dyn Fn(&Params) -> f64| std::array::from_fn(|l| f(models[lane(l)]));
        Ctx {
            omega_c: each(&|p| 2.0 * PI * p.impedance_filter_hz),
            q_t: each(&|p| p.rho * p.s1 * span4(p)),
            q_rot: each(&|p| p.c_rot * p.rho * p.s2 * span4(p)),
            r_cop: each(&|p| p.r_cop()),
            inv_r_cop: each(&|p| 1.0 / p.r_cop()),
            z_cop: each(&|p| p.z_cop()),
            u0: each(&|p| p.u0),
            h0: each(&|p| p.h0),
            b_psi: each(&|p| p.b_psi),
            inv_j_psi: each(&|p| 1.0 / p.j_psi),
            j_phi: each(&|p| p.j_phi),
            b_phi: each(&|p| p.b_phi),
            inv_8_a2r6: each(&|p| 1.0 / (8.0 * p.a2r6)),
            mg: each(&|p| p.m_body * p.g),
            b_v: each(&|p| p.b_v),
            inv_m: each(&|p| 1.0 / p.m_body),
            j: std::array::from_fn(|l| {
                let p = models[lane(l)];
                [p.j_roll, p.j_pitch, p.j_yaw]
            }),
            inv_j: std::array::from_fn(|l| {
                let p = models[lane(l)];
                [1.0 / p.j_roll, 1.0 / p.j_pitch, 1.0 / p.j_yaw]
            }),
            k_gain: each(&|p| p.k_rot_gain),
        }
    }
}

/// What each lane brings of its own besides its state: its command and its disturbance.
struct Inputs<const L: usize> {
    /// Commanded stroke bias (rad).
    bias: [f64; L],
    /// The impedance filters' targets, `[RIGHT, LEFT]`: log10 k_rot and psi0 (rad).
    log10_krot: [[f64; L]; 2],
    psi0: [[f64; L]; 2],
    /// External force, world axes (N), and torque, body axes (N*m).
    force: [[f64; L]; 3],
    torque: [[f64; L]; 3],
}

impl<const L: usize> Inputs<L> {
    /// Lanes past the end of `cmds` repeat its last entry, so that they compute finite numbers.
    fn new(cmds: &[CycleCommand], dists: &[Disturbance]) -> Self {
        let mut u = Inputs {
            bias: [0.0; L],
            log10_krot: [[0.0; L]; 2],
            psi0: [[0.0; L]; 2],
            force: [[0.0; L]; 3],
            torque: [[0.0; L]; 3],
        };
        for l in 0..L {
            let (cmd, dist) = (&cmds[l.min(cmds.len() - 1)], &dists[l.min(dists.len() - 1)]);
            u.bias[l] = cmd.bias;
            for side in 0..2 {
                let target = FilterTarget::from(&cmd.impedance[side]);
                u.log10_krot[side][l] = target.log10_krot;
                u.psi0[side][l] = target.psi0;
            }
            for k in 0..3 {
                u.force[k][l] = dist.force[k];
                u.torque[k][l] = dist.torque[k];
            }
        }
        u
    }
}

/// The stroke of each wing of each lane at one instant, `[RIGHT, LEFT]`, before the bias
/// filter's share is added (§2.1).
#[derive(Clone, Copy)]
struct Kinematics<const L: usize> {
    phi: [[f64; L]; 2],
    dphi: [[f64; L]; 2],
    ddphi: [[f64; L]; 2],
}

/// [`super::rates`] for all lanes: one branch-free loop over them, written out so that it
/// vectorises. `power` gets each wing's signed stroke power, `[RIGHT, LEFT]`.
///
/// `TWO_PHASES`: some lane's wings are at different points of their strokes (unequal
/// splits), so each wing's stroke angle needs its own sine and cosine. `RELATIVE`: the
/// relative airflow of §3.4 instead of hover airflow.
#[inline(always)]
fn rates<const L: usize, const FMA: bool, const SHARED: bool, const TWO_PHASES: bool, const RELATIVE: bool>(
    c: &Ctx<L>,
    u: &Inputs<L>,
    kin: &Kinematics<L>,
    sign: &[[f64; L]; 2],
    y: &State<L>,
    dy: &mut State<L>,
    power: &mut [[f64; L]; 2],
) {
    for l in 0..L {
        rates_lane::<L, FMA, SHARED, TWO_PHASES, RELATIVE>(c, u, kin, sign, y, dy, power, l);
    }
}

/// One lane of [`rates`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rates_lane<const L: usize, const FMA: bool, const SHARED: bool, const TWO_PHASES: bool, const RELATIVE: bool>(
    c: &Ctx<L>,
    u: &Inputs<L>,
    kin: &Kinematics<L>,
    sign: &[[f64; L]; 2],
    y: &State<L>,
    dy: &mut State<L>,
    power: &mut [[f64; L]; 2],
    l: usize,
) {
    let fma = madd::<FMA>;
    let (qw, qx, qy, qz) = (y[QUAT][l], y[QUAT + 1][l], y[QUAT + 2][l], y[QUAT + 3][l]);
    let inv = 1.0 / fma(qw, qw, fma(qx, qx, fma(qy, qy, qz * qz))).sqrt();
    let (w, x, yy, z) = (qw * inv, qx * inv, qy * inv, qz * inv);
    let r00 = 1.0 - 2.0 * fma(yy, yy, z * z);
    let r01 = 2.0 * fma(x, yy, -(w * z));
    let r02 = 2.0 * fma(x, z, w * yy);
    let r10 = 2.0 * fma(x, yy, w * z);
    let r11 = 1.0 - 2.0 * fma(x, x, z * z);
    let r12 = 2.0 * fma(yy, z, -(w * x));
    let r20 = 2.0 * fma(x, z, -(w * yy));
    let r21 = 2.0 * fma(yy, z, w * x);
    let r22 = 1.0 - 2.0 * fma(x, x, yy * yy);
    let (vx, vy, vz) = (y[VEL][l], y[VEL + 1][l], y[VEL + 2][l]);
    let (ox, oy, oz) = (y[OMEGA][l], y[OMEGA + 1][l], y[OMEGA + 2][l]);
    let body = Body { v: [vx, vy, vz], omega: [ox, oy, oz] };
    // The stroke-bias filter (§2.1, §6), shared by both wings.
    let dbias = c.omega_c[l] * (u.bias[l] - y[BIAS][l]);
    let ddbias = -c.omega_c[l] * dbias;
    // The stroke: the first lane's when all share it, so that it stays in registers.
    let (k, m) = (kin, if SHARED { 0 } else { l });
    let geometry = |side: usize, (sin_phi, cos_phi): (f64, f64)| {
        let dphi = dbias + k.dphi[side][m];
        WingGeometry { sin_phi, cos_phi, dphi, ddphi: ddbias + k.ddphi[side][m], q: c.q_t[l] * dphi * dphi }
    };
    let phi_r = sin_cos::<FMA>(y[BIAS][l] + k.phi[RIGHT][m]);
    // Under equal splits both wings are at the same stroke angle: one sine and cosine.
    let phi_l = if TWO_PHASES { sin_cos::<FMA>(y[BIAS][l] + k.phi[LEFT][m]) } else { phi_r };
    let geo = [geometry(RIGHT, phi_r), geometry(LEFT, phi_l)];
    // Both wings, written out (no inner loop, so that the loop over lanes vectorises); their
    // transcendentals side by side, so that even one vehicle's pair shares vector instructions.
    let trig = WING.map(|i| sin_cos::<FMA>(y[i][l]));
    // §2.4: the spring's stiffness, k_rot_gain times the filtered command.
    let krot = WING.map(|i| c.k_gain[l] * exp::<FMA>(y[i + 2][l] * LN_10));
    let r = wing_lane::<L, FMA, RELATIVE>(c, u, &geo[RIGHT], &body, sign[RIGHT][m], y, dy, l, RIGHT, trig[0], krot[0]);
    let lw = wing_lane::<L, FMA, RELATIVE>(c, u, &geo[LEFT], &body, sign[LEFT][m], y, dy, l, LEFT, trig[1], krot[1]);
    let (fx, fy, fz) = (r.f[0] + lw.f[0], r.f[1] + lw.f[1], r.f[2] + lw.f[2]);
    let (tx, ty, tz) = (r.t[0] + lw.t[0], r.t[1] + lw.t[1], r.t[2] + lw.t[2]);
    // The stroke energy is integrated by the step, from the signed powers (§4).
    dy[E_STROKE][l] = 0.0;
    (power[0][l], power[1][l]) = (r.p_stroke, lw.p_stroke);
    dy[E_IMP][l] = r.p_imp + lw.p_imp;
    // §3.3, with gravity and the external force turned into body axes by R^T.
    let (ex, ey, ez) = (u.force[0][l], u.force[1][l], u.force[2][l]);
    let ex_b = fma(r00, ex, fma(r10, ey, r20 * ez));
    let ey_b = fma(r01, ex, fma(r11, ey, r21 * ez));
    let ez_b = fma(r02, ex, fma(r12, ey, r22 * ez));
    let drag = c.b_v[l] * fma(vx, vx, fma(vy, vy, vz * vz)).sqrt();
    let force = |f: f64, r: f64, v: f64, e: f64| fma(-c.mg[l], r, fma(-drag, v, f + e));
    dy[VEL][l] = fma(force(fx, r20, vx, ex_b), c.inv_m[l], -fma(oy, vz, -(oz * vy)));
    dy[VEL + 1][l] = fma(force(fy, r21, vy, ey_b), c.inv_m[l], -fma(oz, vx, -(ox * vz)));
    dy[VEL + 2][l] = fma(force(fz, r22, vz, ez_b), c.inv_m[l], -fma(ox, vy, -(oy * vx)));
    let ([jx, jy, jz], [ix, iy, iz]) = (c.j[l], c.inv_j[l]);
    // J Omega_dot = torque - Omega x (J Omega).
    dy[OMEGA][l] = (tx + u.torque[0][l] - (jz - jy) * (oy * oz)) * ix;
    dy[OMEGA + 1][l] = (ty + u.torque[1][l] - (jx - jz) * (oz * ox)) * iy;
    dy[OMEGA + 2][l] = (tz + u.torque[2][l] - (jy - jx) * (ox * oy)) * iz;
    dy[POS][l] = fma(r00, vx, fma(r01, vy, r02 * vz));
    dy[POS + 1][l] = fma(r10, vx, fma(r11, vy, r12 * vz));
    dy[POS + 2][l] = fma(r20, vx, fma(r21, vy, r22 * vz));
    dy[QUAT][l] = 0.5 * -fma(qx, ox, fma(qy, oy, qz * oz));
    dy[QUAT + 1][l] = 0.5 * fma(qw, ox, fma(qy, oz, -(qz * oy)));
    dy[QUAT + 2][l] = 0.5 * fma(qw, oy, fma(qz, ox, -(qx * oz)));
    dy[QUAT + 3][l] = 0.5 * fma(qw, oz, fma(qx, oy, -(qy * ox)));
    dy[BIAS][l] = dbias;
}

/// What one wing of a lane sees of its stroke at one instant.
struct WingGeometry {
    sin_phi: f64,
    cos_phi: f64,
    /// phi_dot and phi_ddot, the bias filter's share included.
    dphi: f64,
    ddphi: f64,
    /// rho S1 R^4 phi_dot^2 (N).
    q: f64,
}

/// The body's motion, body axes: velocity (m/s) and angular velocity (rad/s).
struct Body {
    v: [f64; 3],
    omega: [f64; 3],
}

/// What one wing adds to its lane: force and torque about the centre of mass (body axes)
/// and its powers.
struct WingOut {
    f: [f64; 3],
    t: [f64; 3],
    /// Signed: tau_phi phi_dot (§4).
    p_stroke: f64,
    p_imp: f64,
}

/// One wing of one lane (`side` [`super::RIGHT`] or [`super::LEFT`]), given sin and cos of
/// its pitch, its stiffness and the sign `s_stroke` of its half-stroke.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn wing_lane<const L: usize, const FMA: bool, const RELATIVE: bool>(
    c: &Ctx<L>,
    u: &Inputs<L>,
    g: &WingGeometry,
    body: &Body,
    s_stroke: f64,
    y: &State<L>,
    dy: &mut State<L>,
    l: usize,
    side: usize,
    (sin_psi, cos_psi): (f64, f64),
    krot: f64,
) -> WingOut {
    let mirror = if side == super::RIGHT { 1.0 } else { -1.0 };
    let i = WING[side];
    let (psi, dpsi, logk, psi0) = (y[i][l], y[i + 1][l], y[i + 2][l], y[i + 3][l]);
    let fma = madd::<FMA>;
    // §3.2: centre of pressure in this wing's own (right-wing) axes.
    let (sin_phi, cos_phi) = (g.sin_phi, g.cos_phi);
    let z_sin_psi = c.z_cop[l] * sin_psi;
    let cx = fma(c.r_cop[l], sin_phi, fma(z_sin_psi, cos_phi, c.u0[l]));
    let cy = fma(-c.r_cop[l], cos_phi, z_sin_psi * sin_phi);
    let cz = fma(-c.z_cop[l], cos_psi, c.h0[l] + c.z_cop[l]);
    // The force in the wing's stroke plane: along e_t, along z, and the normal force.
    let (s, along_t, lift, normal) = if RELATIVE {
        relative_force::<L, FMA>(c, l, g, body, mirror, [cx, cy, cz], s_stroke, sin_psi, cos_psi, dpsi)
    } else {
        // §2.2-2.3, hover airflow: sin(alpha) = cos(psi), cos(alpha) = -s sin(psi);
        // F_N = rho S1 R^4 C_N phi_dot^2 + c_rot rho S2 R^4 alpha_dot |phi_dot|, alpha_dot = s psi_dot.
        let s = s_stroke;
        let (sin_a, cos_a) = (cos_psi, -s * sin_psi);
        let normal = fma(g.q * 3.4, sin_a, c.q_rot[l] * s * g.dphi.abs() * dpsi);
        let tangential = tangential::<FMA>(g.q, cos_a);
        (s, -s * fma(normal, sin_a, tangential * cos_a), fma(normal, cos_a, -(tangential * sin_a)), normal)
    };
    // §2.4 and the 10 Hz filters.
    let defl = psi - psi0;
    let dlogk = c.omega_c[l] * (u.log10_krot[side][l] - logk);
    let dpsi0 = c.omega_c[l] * (u.psi0[side][l] - psi0);
    let dk = krot * LN_10 * dlogk;
    dy[i][l] = dpsi;
    dy[i + 1][l] = fma(-c.b_psi[l], dpsi, fma(-krot, defl, -(s * c.z_cop[l] * normal))) * c.inv_j_psi[l];
    dy[i + 2][l] = dlogk;
    dy[i + 3][l] = dpsi0;
    // §3.2: force and centre of pressure in body axes, the left wing's mirrored in y.
    let cy = mirror * cy;
    let (wx, wy, wz) = (along_t * cos_phi, mirror * along_t * sin_phi, lift);
    WingOut {
        f: [wx, wy, wz],
        t: [fma(cy, wz, -(cz * wy)), fma(cz, wx, -(cx * wz)), fma(cx, wy, -(cy * wx))],
        // §4.
        p_stroke: fma(-c.r_cop[l], along_t, fma(c.j_phi[l], g.ddphi, c.b_phi[l] * g.dphi)) * g.dphi,
        p_imp: fma(krot * krot * dk, c.inv_8_a2r6[l], fma(0.5 * dk * defl, defl, -(krot * defl * dpsi0))).abs(),
    }
}

/// The tangential force q C_T (§2.3) for the dynamic pressure factor `q` (N) and cos(alpha):
/// C_T = 0.4 cos^2(2 alpha) for alpha <= pi/4, 0 beyond
/// ([`crate::aero::tangential_coefficient_of_cos`], branch-free).
#[inline(always)]
fn tangential<const FMA: bool>(q: f64, cos_a: f64) -> f64 {
    let c2 = madd::<FMA>(2.0 * cos_a, cos_a, -1.0);
    if cos_a >= FRAC_1_SQRT_2 {
        q * 0.4 * c2 * c2
    } else {
        0.0
    }
}

/// [`crate::aero::relative_force_trig`] for one wing of one lane: the body's motion seen
/// from the wing's own axes (its velocity mirrored for the left wing, its angular velocity
/// as a pseudovector), at the centre of pressure `cop` (wing axes), plus the flapping.
/// Returns s, the force along e_t and along z, and the normal force.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn relative_force<const L: usize, const FMA: bool>(
    c: &Ctx<L>,
    l: usize,
    g: &WingGeometry,
    body: &Body,
    mirror: f64,
    [cx, cy, cz]: [f64; 3],
    s_stroke: f64,
    sin_psi: f64,
    cos_psi: f64,
    dpsi: f64,
) -> (f64, f64, f64, f64) {
    let fma = madd::<FMA>;
    let ([vx, vy, vz], [ox, oy, oz]) = (body.v, body.omega);
    let (vy, ox, oz) = (mirror * vy, mirror * ox, mirror * oz);
    // §3.4: u = v + Omega x cop, and u_t adds the flapping phi_dot r_CoP.
    let ux = vx + fma(oy, cz, -(oz * cy));
    let uy = vy + fma(oz, cx, -(ox * cz));
    let u_z = vz + fma(ox, cy, -(oy * cx));
    let u_t = fma(ux, g.cos_phi, uy * g.sin_phi) + g.dphi * c.r_cop[l];
    let speed = fma(u_t, u_t, u_z * u_z).sqrt();
    let s = if u_t == 0.0 { s_stroke } else { u_t.signum() };
    // At rest the wing feels no force; a unit speed keeps the arithmetic finite meanwhile.
    let still = speed == 0.0;
    let inv_speed = 1.0 / if still { 1.0 } else { speed };
    let (d_t, d_z) = (u_t * inv_speed, u_z * inv_speed);
    let cos_a = fma(-d_t, sin_psi, d_z * cos_psi).clamp(-1.0, 1.0);
    let sin_a = fma(-cos_a, cos_a, 1.0).sqrt();
    let rate = speed * c.inv_r_cop[l];
    let q = c.q_t[l] * rate * rate;
    let normal = fma(q * 3.4, sin_a, c.q_rot[l] * (s * dpsi * rate));
    let tangential = tangential::<FMA>(q, cos_a);
    let lift = fma(normal, cos_a, -(tangential * sin_a));
    let drag = fma(normal, sin_a, tangential * cos_a);
    // Drag along -d; lift along s (-d_z, d_t).
    let along_t = fma(-drag, d_t, -(lift * s * d_z));
    let along_z = fma(-drag, d_z, lift * s * d_t);
    let zero = |x: f64| if still { 0.0 } else { x };
    (s, zero(along_t), zero(along_z), zero(normal))
}

/// What one call of the kernel steps: up to `L` vehicles, and each one's model, command,
/// disturbance and fraction of its cycle (in (0, 1]).
struct Group<'a> {
    models: &'a [&'a Params],
    group: &'a mut [VehicleState],
    cmds: &'a [CycleCommand],
    dists: &'a [Disturbance],
    fractions: &'a [f64],
}

/// One stroke cycle (or `fractions[i]` of one) for up to `L` vehicles, each under its own
/// command and disturbance, as [`super::step_cycle_plain`] and [`super::step_part_of_cycle`]
/// do it for each. The caller has validated the commands and the fractions.
///
/// Each lane follows its own [`CyclePlan`]: its own stroke frequency and splits, cut at its
/// own reversals. The lanes advance one substep together; a lane whose cycle has fewer
/// substeps than another's (rounding of the pieces) sits out the last ones unchanged. When
/// all lanes share the stroke timing (the impedance actuation's case), the stroke
/// kinematics are evaluated once per stage for all of them.
///
/// `models[i]` is vehicle i's model; the models share their airflow (the caller checks).
///
/// A lane's arithmetic does not depend on `L` or on the other lanes (no libm, and no
/// operation that the compiler may fuse or reorder), so a vehicle gets the same bits in any
/// group as alone. It does depend on the build that the CPU selects: the AVX-512 and the
/// AVX2 builds fuse multiply-adds (one rounding) and agree with each other bit for bit; the
/// portable build does not, and agrees with them to rounding.
pub(super) fn step_group<const L: usize>(
    models: &[&Params],
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
    fractions: &[f64],
) {
    step_group_in::<L>(Build::detect(), models, group, cmds, dists, fractions)
}

/// [`step_group`] in the build `build` (panics if this CPU cannot run it).
fn step_group_in<const L: usize>(
    build: Build,
    models: &[&Params],
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
    fractions: &[f64],
) {
    assert!(build.runs_here(), "this CPU cannot run the {} build", build.name());
    // The kernel's variant, each compiled on its own: the stroke timing shared by all lanes
    // or each lane's own, one or two stroke angles per lane, hover or relative airflow. The
    // timing is shared when the commands, the cuts and the models' strokes are.
    let (c0, p0) = (&cmds[0], models[0]);
    let shared = cmds.iter().all(|c| c.omega == c0.omega && c.split == c0.split)
        && fractions.iter().all(|&f| f == fractions[0])
        && models
            .iter()
            .all(|p| p.stroke_amplitude == p0.stroke_amplitude && p.substeps_per_cycle == p0.substeps_per_cycle);
    let two_phases = cmds.iter().any(|c| c.split[0] != c.split[1]);
    let relative = p0.airflow == Airflow::Relative;
    let run = match (shared, two_phases, relative) {
        (true, false, false) => step_variant::<L, true, false, false>,
        (true, true, false) => step_variant::<L, true, true, false>,
        (true, false, true) => step_variant::<L, true, false, true>,
        (true, true, true) => step_variant::<L, true, true, true>,
        (false, false, false) => step_variant::<L, false, false, false>,
        (false, true, false) => step_variant::<L, false, true, false>,
        (false, false, true) => step_variant::<L, false, false, true>,
        (false, true, true) => step_variant::<L, false, true, true>,
    };
    run(build, Group { models, group, cmds, dists, fractions })
}

/// [`step_group`] in one variant and one build, which this CPU runs ([`step_group_in`]).
fn step_variant<const L: usize, const SHARED: bool, const TWO_PHASES: bool, const RELATIVE: bool>(
    build: Build,
    g: Group<'_>,
) {
    match build {
        // SAFETY: the CPU has the features that `step_group_avx512` was compiled for
        // (`step_group_in` checked).
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Build::Avx512 => unsafe { step_group_avx512::<L, SHARED, TWO_PHASES, RELATIVE>(g) },
        // SAFETY: the CPU has the features that `step_group_avx2` was compiled for.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Build::Avx2 => unsafe { step_group_avx2::<L, SHARED, TWO_PHASES, RELATIVE>(g) },
        _ => step_group_portable::<L, SHARED, TWO_PHASES, RELATIVE>(g),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
fn step_group_avx512<const L: usize, const SHARED: bool, const TWO_PHASES: bool, const RELATIVE: bool>(g: Group<'_>) {
    step_group_impl::<L, true, SHARED, TWO_PHASES, RELATIVE>(g)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_group_avx2<const L: usize, const SHARED: bool, const TWO_PHASES: bool, const RELATIVE: bool>(g: Group<'_>) {
    step_group_impl::<L, true, SHARED, TWO_PHASES, RELATIVE>(g)
}

/// The build for any CPU. (On CPUs without FMA, `mul_add` would be a slow library call, so
/// this build keeps multiplications and additions apart.)
fn step_group_portable<const L: usize, const SHARED: bool, const TWO_PHASES: bool, const RELATIVE: bool>(g: Group<'_>) {
    step_group_impl::<L, false, SHARED, TWO_PHASES, RELATIVE>(g)
}

/// The ETDRK4 coefficients ([`super::Etd`]) of each lane's current substep, laid out as
/// the state, component by component and lane by lane, so that the combinations of the
/// stages are plain loops over contiguous memory.
struct Coefficients<const L: usize> {
    e: State<L>,
    e_half: State<L>,
    q: State<L>,
    f1: State<L>,
    f2: State<L>,
    f3: State<L>,
}

impl<const L: usize> Coefficients<L> {
    /// Sets lane `l`'s coefficients to `etd`.
    fn set(&mut self, l: usize, etd: &[Etd; N]) {
        for (i, k) in etd.iter().enumerate() {
            (self.e[i][l], self.e_half[i][l], self.q[i][l]) = (k.e, k.e_half, k.q);
            (self.f1[i][l], self.f2[i][l], self.f3[i][l]) = (k.f1, k.f2, k.f3);
        }
    }
}

impl<const L: usize> Coefficients<L> {
    // The stages of ETDRK4 (Cox & Matthews 2002; see `super::etd_rk4_step`), element by
    // element over the flattened state.

    /// out = e^{Lh/2} x + q n: the first and second stages.
    #[inline(always)]
    fn half_step(&self, out: &mut State<L>, x: &State<L>, n: &State<L>) {
        let (out, e_half, q) = (out.as_flattened_mut(), self.e_half.as_flattened(), self.q.as_flattened());
        let (x, n) = (x.as_flattened(), n.as_flattened());
        for j in 0..out.len() {
            out[j] = e_half[j] * x[j] + q[j] * n[j];
        }
    }

    /// out = e^{Lh/2} a + q (2 n_b - n_u): the third stage.
    #[inline(always)]
    fn third_stage(&self, out: &mut State<L>, a: &State<L>, nb: &State<L>, nu: &State<L>) {
        let (out, e_half, q) = (out.as_flattened_mut(), self.e_half.as_flattened(), self.q.as_flattened());
        let (a, nb, nu) = (a.as_flattened(), nb.as_flattened(), nu.as_flattened());
        for j in 0..out.len() {
            out[j] = e_half[j] * a[j] + q[j] * (2.0 * nb[j] - nu[j]);
        }
    }

    /// y <- e^{Lh} y + f1 n_u + 2 f2 (n_a + n_b) + f3 n_c: the step.
    #[inline(always)]
    fn step(&self, y: &mut State<L>, [nu, na, nb, nc]: [&State<L>; 4]) {
        let (e, f1, f2, f3) =
            (self.e.as_flattened(), self.f1.as_flattened(), self.f2.as_flattened(), self.f3.as_flattened());
        let (nu, na, nb, nc) = (nu.as_flattened(), na.as_flattened(), nb.as_flattened(), nc.as_flattened());
        let y = y.as_flattened_mut();
        for j in 0..y.len() {
            y[j] = e[j] * y[j] + f1[j] * nu[j] + 2.0 * f2[j] * (na[j] + nb[j]) + f3[j] * nc[j];
        }
    }
}

/// Where each lane is in its cycle: the piece of its [`CyclePlan`] and the substep within
/// it, with what that piece fixes (lane by lane, and for each wing its half-stroke).
struct Timing<const L: usize> {
    piece: [usize; L],
    substep: [u32; L],
    /// The piece's start (s from the start of the cycle) and substep length (s).
    t0: [f64; L],
    h: [f64; L],
    /// Each wing's half-stroke ([`HalfStroke`], field by field), the sign s of its stroke
    /// and the time at which it started (s), `[RIGHT, LEFT]`.
    amplitude: [[f64; L]; 2],
    bias: [[f64; L]; 2],
    omega_h: [[f64; L]; 2],
    phase: [[f64; L]; 2],
    sign: [[f64; L]; 2],
    half_start: [[f64; L]; 2],
    etd: Coefficients<L>,
    /// The coefficients last worked out, their substep (s) and their model: the lanes of a
    /// group mostly share them.
    last_etd: Option<(f64, *const Params, [Etd; N])>,
}

impl<const L: usize> Timing<L> {
    fn new() -> Self {
        let (lanes, wings, zeros) = ([0.0; L], [[0.0; L]; 2], [[0.0; L]; N]);
        Timing {
            piece: [0; L],
            substep: [0; L],
            t0: lanes,
            h: lanes,
            amplitude: wings,
            bias: wings,
            omega_h: wings,
            phase: wings,
            sign: wings,
            half_start: wings,
            etd: Coefficients { e: zeros, e_half: zeros, q: zeros, f1: zeros, f2: zeros, f3: zeros },
            last_etd: None,
        }
    }

    /// Lane `l` starts `piece`.
    fn enter(&mut self, p: &Params, l: usize, piece: &Piece) {
        (self.t0[l], self.h[l], self.substep[l]) = (piece.t0, piece.h, 0);
        for side in 0..2 {
            let ph = &piece.phases[side];
            let half = ph.stroke.half(ph.half);
            (self.amplitude[side][l], self.bias[side][l]) = (half.amplitude, half.bias);
            (self.omega_h[side][l], self.phase[side][l]) = (half.omega_h, half.phase);
            (self.sign[side][l], self.half_start[side][l]) = (ph.half.sign(), ph.half_start);
        }
        let etd = match self.last_etd {
            Some((h, model, etd)) if h == piece.h && std::ptr::eq(model, p) => etd,
            _ => super::etd_coefficients(p, piece.h),
        };
        self.last_etd = Some((piece.h, p, etd));
        self.etd.set(l, &etd);
    }

    /// The stroke kinematics of every lane at its own time `t` (s from its cycle's start):
    /// the first lane's alone when all lanes share the timing (`SHARED`), the right wing's
    /// alone when the wings share it (not `TWO_PHASES`).
    #[inline(always)]
    fn kinematics<const FMA: bool, const SHARED: bool, const TWO_PHASES: bool>(
        &self,
        t: &[f64; L],
        out: &mut Kinematics<L>,
    ) {
        let lanes = if SHARED { 1 } else { L };
        for side in 0..if TWO_PHASES { 2 } else { 1 } {
            for l in 0..lanes {
                let half = HalfStroke {
                    amplitude: self.amplitude[side][l],
                    bias: self.bias[side][l],
                    omega_h: self.omega_h[side][l],
                    phase: self.phase[side][l],
                };
                let k = half.kinematics_with(t[l] - self.half_start[side][l], sin_cos::<FMA>);
                (out.phi[side][l], out.dphi[side][l], out.ddphi[side][l]) = (k.phi, k.dphi, k.ddphi);
            }
        }
        if !TWO_PHASES {
            (out.phi[LEFT], out.dphi[LEFT], out.ddphi[LEFT]) = (out.phi[RIGHT], out.dphi[RIGHT], out.ddphi[RIGHT]);
        }
    }

    /// [`Timing::kinematics`] for lane `l` alone, at its time `t` (s).
    #[inline(always)]
    fn lane_kinematics<const FMA: bool, const TWO_PHASES: bool>(&self, l: usize, t: f64, out: &mut Kinematics<L>) {
        for side in 0..2 {
            if side == LEFT && !TWO_PHASES {
                (out.phi[LEFT][l], out.dphi[LEFT][l], out.ddphi[LEFT][l]) =
                    (out.phi[RIGHT][l], out.dphi[RIGHT][l], out.ddphi[RIGHT][l]);
                continue;
            }
            let half = HalfStroke {
                amplitude: self.amplitude[side][l],
                bias: self.bias[side][l],
                omega_h: self.omega_h[side][l],
                phase: self.phase[side][l],
            };
            let k = half.kinematics_with(t - self.half_start[side][l], sin_cos::<FMA>);
            (out.phi[side][l], out.dphi[side][l], out.ddphi[side][l]) = (k.phi, k.dphi, k.ddphi);
        }
    }
}

/// The kernel: one cycle of the group, substep by substep, all lanes at once (see
/// [`step_group`]). Where a lane starts a piece of its cycle plan it takes the piece's
/// timing and coefficients; once its cycle is done it sits the remaining substeps out.
#[inline(always)]
fn step_group_impl<
    const L: usize,
    const FMA: bool,
    const SHARED: bool,
    const TWO_PHASES: bool,
    const RELATIVE: bool,
>(
    g: Group<'_>,
) {
    let Group { models, group, cmds, dists, fractions } = g;
    debug_assert!(!group.is_empty() && group.len() <= L && cmds.len() == group.len() && dists.len() == group.len());
    debug_assert!(models.len() == group.len());
    debug_assert!(fractions.len() == group.len() && fractions.iter().all(|&f| f > 0.0 && f <= 1.0));
    // Unused lanes repeat the last vehicle, so they compute finite numbers.
    let lane = |l: usize| l.min(group.len() - 1);
    let mut y: State<L> = [[0.0; L]; N];
    for l in 0..L {
        let row = super::pack(&group[lane(l)]);
        for k in 0..N {
            y[k][l] = row[k];
        }
    }
    let inputs = Inputs::<L>::new(cmds, dists);
    let ctx = Ctx::<L>::new(models, lane);
    let plans: [CyclePlan; L] = std::array::from_fn(|l| {
        let (plan, fraction) = (CyclePlan::new(models[lane(l)], &cmds[lane(l)]), fractions[lane(l)]);
        if fraction < 1.0 {
            plan.until(fraction * plan.period)
        } else {
            plan
        }
    });
    let substeps: [u32; L] = plans.map(|plan| plan.substeps());
    let total = substeps.iter().copied().max().unwrap_or(0);
    let mut timing = Timing::<L>::new();
    let zero = Kinematics { phi: [[0.0; L]; 2], dphi: [[0.0; L]; 2], ddphi: [[0.0; L]; 2] };
    let (mut k0, mut k1, mut k2) = (zero, zero, zero);
    let (mut nu, mut na, mut nb, mut nc) = ([[0.0; L]; N], [[0.0; L]; N], [[0.0; L]; N], [[0.0; L]; N]);
    let (mut a, mut b, mut c) = ([[0.0; L]; N], [[0.0; L]; N], [[0.0; L]; N]);
    let (mut pu, mut pa, mut pb, mut pc) = ([[0.0; L]; 2], [[0.0; L]; 2], [[0.0; L]; 2], [[0.0; L]; 2]);
    let mut held = y;
    for step in 0..total {
        // Lanes that start a piece take its timing; their first stage is evaluated afresh.
        let mut fresh = false;
        for l in 0..L {
            let (piece, plan) = (timing.piece[l], &plans[l]);
            if step == 0 {
                timing.enter(models[lane(l)], l, &plan.pieces[0]);
                fresh = true;
            } else if timing.substep[l] == plan.pieces[piece].n && piece + 1 < plan.len {
                timing.piece[l] = piece + 1;
                timing.enter(models[lane(l)], l, &plan.pieces[piece + 1]);
                fresh = true;
            }
        }
        let t: [f64; L] = std::array::from_fn(|l| timing.t0[l] + f64::from(timing.substep[l]) * timing.h[l]);
        if fresh {
            // The end of one substep is the start of the next: its kinematics are reused,
            // except where a piece starts.
            if SHARED {
                timing.kinematics::<FMA, SHARED, TWO_PHASES>(&t, &mut k0);
            } else {
                for l in (0..L).filter(|&l| timing.substep[l] == 0) {
                    timing.lane_kinematics::<FMA, TWO_PHASES>(l, t[l], &mut k0);
                }
            }
        }
        let mid: [f64; L] = std::array::from_fn(|l| t[l] + 0.5 * timing.h[l]);
        let end: [f64; L] = std::array::from_fn(|l| t[l] + timing.h[l]);
        timing.kinematics::<FMA, SHARED, TWO_PHASES>(&mid, &mut k1);
        timing.kinematics::<FMA, SHARED, TWO_PHASES>(&end, &mut k2);
        // Lanes whose cycle is done sit this substep out.
        let idle = substeps.iter().any(|&n| n <= step);
        if idle {
            held = y;
        }
        let (sign, etd) = (&timing.sign, &timing.etd);
        rates::<L, FMA, SHARED, TWO_PHASES, RELATIVE>(&ctx, &inputs, &k0, sign, &y, &mut nu, &mut pu);
        etd.half_step(&mut a, &y, &nu);
        rates::<L, FMA, SHARED, TWO_PHASES, RELATIVE>(&ctx, &inputs, &k1, sign, &a, &mut na, &mut pa);
        etd.half_step(&mut b, &y, &na);
        rates::<L, FMA, SHARED, TWO_PHASES, RELATIVE>(&ctx, &inputs, &k1, sign, &b, &mut nb, &mut pb);
        etd.third_stage(&mut c, &a, &nb, &nu);
        rates::<L, FMA, SHARED, TWO_PHASES, RELATIVE>(&ctx, &inputs, &k2, sign, &c, &mut nc, &mut pc);
        etd.step(&mut y, [&nu, &na, &nb, &nc]);
        // §4: the stroke power counts by magnitude, integrated across its sign changes.
        for side in 0..2 {
            for l in 0..L {
                y[E_STROKE][l] +=
                    timing.h[l] * abs_simpson(pu[side][l], 0.5 * (pa[side][l] + pb[side][l]), pc[side][l]);
            }
        }
        for l in 0..L {
            let norm = (y[QUAT][l] * y[QUAT][l]
                + y[QUAT + 1][l] * y[QUAT + 1][l]
                + y[QUAT + 2][l] * y[QUAT + 2][l]
                + y[QUAT + 3][l] * y[QUAT + 3][l])
                .sqrt();
            for q in &mut y[QUAT..QUAT + 4] {
                q[l] /= norm;
            }
        }
        if idle {
            for l in (0..L).filter(|&l| substeps[l] <= step) {
                for k in 0..N {
                    y[k][l] = held[k][l];
                }
            }
        }
        k0 = k2;
        for n in &mut timing.substep {
            *n += 1;
        }
    }
    for (l, state) in group.iter_mut().enumerate() {
        let mut row = [0.0; N];
        for k in 0..N {
            row[k] = y[k][l];
        }
        super::finish_cycle(state, &row, plans[l].stop);
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::trim::trim;

    /// A vehicle model and a group of vehicles, with their commands and disturbances.
    type Case = (Params, Vec<VehicleState>, Vec<CycleCommand>, Vec<Disturbance>);

    /// Eight vehicles off the hover orbit, each with a command and a disturbance of its own,
    /// all with one stroke timing.
    fn group(omega_ratio: f64, split: f64) -> Case {
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let start = VehicleState::hovering(&p, k).unwrap();
        let mut states = vec![start; LANES];
        let (mut cmds, mut dists) = (Vec::new(), Vec::new());
        for (i, s) in states.iter_mut().enumerate() {
            let f = i as f64;
            (s.position.x, s.rates.x, s.wings[0].psi) = (1e-3 * f, 0.01 * f, s.wings[0].psi + 0.01 * f);
            cmds.push(CycleCommand::symmetric(
                k * (0.8 + 0.03 * f),
                0.1 - 0.02 * f,
                omega_ratio * p.stroke_omega,
                split,
                0.01 * f,
            ));
            dists.push(Disturbance {
                force: Vector3::new(1e-4 * f, 0.0, 3e-4) * p.weight_N(),
                torque: Vector3::new(1e-7, 0.0, -1e-7 * f),
            });
        }
        (p, states, cmds, dists)
    }

    /// Every variant of the kernel: shared timing, per-lane timing with unequal splits, and
    /// both in relative airflow.
    fn variants() -> Vec<Case> {
        let shared = group(0.97, 0.55);
        let mut own = group(1.0, 0.5);
        for (i, cmd) in own.2.iter_mut().enumerate() {
            (cmd.omega, cmd.split) = (cmd.omega * (0.95 + 0.02 * i as f64), [0.5 - 0.01 * i as f64, 0.45]);
        }
        let relative = |(p, s, c, d)| (Params { airflow: Airflow::Relative, ..p }, s, c, d);
        vec![shared.clone(), own.clone(), relative(shared), relative(own)]
    }

    #[test]
    fn the_portable_build_agrees_with_the_one_this_cpu_runs() {
        for (p, states, cmds, dists) in variants() {
            let (mut native, mut portable) = (states.clone(), states);
            for _ in 0..5 {
                step_group::<LANES>(&[&p; LANES], &mut native, &cmds, &dists, &[1.0; LANES]);
                step_group_in::<LANES>(Build::Portable, &[&p; LANES], &mut portable, &cmds, &dists, &[1.0; LANES]);
            }
            for (a, b) in native.iter().zip(&portable) {
                for (x, y) in a.to_array().iter().zip(b.to_array()) {
                    assert!((x - y).abs() <= 1e-12 * x.abs().max(1e-3), "{:?}: {x} {y}", p.airflow);
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_and_avx512_builds_agree_bit_for_bit() {
        if Build::detect() != Build::Avx512 {
            return; // this CPU can run only one of them
        }
        for (p, states, cmds, dists) in variants() {
            let (mut wide, mut narrow) = (states.clone(), states);
            step_group_in::<LANES>(Build::Avx512, &[&p; LANES], &mut wide, &cmds, &dists, &[1.0; LANES]);
            step_group_in::<LANES>(Build::Avx2, &[&p; LANES], &mut narrow, &cmds, &dists, &[1.0; LANES]);
            assert_eq!(wide, narrow);
        }
    }

    #[test]
    fn the_kernels_match_libm() {
        fn check<const FMA: bool>() {
            for i in -2000..=2000 {
                let x = f64::from(i) * 0.00731 + 1e-3;
                let (s, c) = sin_cos::<FMA>(x);
                assert!((s - x.sin()).abs() <= 2.0 * f64::EPSILON, "sin {x}");
                assert!((c - x.cos()).abs() <= 2.0 * f64::EPSILON, "cos {x}");
                let e = x * 0.5;
                assert!((exp::<FMA>(e) / e.exp() - 1.0).abs() <= 4.0 * f64::EPSILON, "exp {e}");
            }
        }
        check::<true>();
        check::<false>();
    }
}
