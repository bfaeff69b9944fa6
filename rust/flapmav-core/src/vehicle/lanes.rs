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
//! Each lane has its own command (impedance and bias) and disturbance; the lanes of a group
//! share the stroke timing (omega and split). It covers hover airflow with equal splits on
//! both wings; everything else takes the plain path. Tests hold it to the plain path within
//! 1e-12, and a vehicle to the same bits whatever its group.

// The kernel constants are fdlibm's, digit for digit.
#![allow(clippy::excessive_precision)]

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_2_PI, LN_10, PI};

use super::{CycleCommand, Disturbance, Etd, VehicleState, BIAS, E_IMP, E_STROKE, N, OMEGA, POS, QUAT, VEL, WING};
use crate::energy::abs_simpson;
use crate::params::{Airflow, Params};
use crate::simd::Build;
use crate::stroke::{Half, Stroke, StrokeKinematics};
use crate::wing::FilterTarget;

/// Vehicles per lane group.
pub const LANES: usize = 8;
/// The smallest group worth a lane step: below it, vehicles go one at a time.
pub const MIN_GROUP: usize = 3;
/// Floating-point operations per vehicle and substep of the lane kernel, counted by hand
/// from the code below (a fused multiply-add counts two; abs, round, floor, comparisons and
/// selections count none):
///
/// - one evaluation of the derivative, 515: attitude (quaternion norm and rotation matrix)
///   52, stroke and bias filter 7, sin_cos(phi) 42, two sin_cos(psi) 84, two exp 66 (k_rot),
///   the two wings' forces, pitch, filters, torques and powers 2 x 75, the sums 8, the body
///   (drag, gravity, disturbance, Euler, kinematics) 106;
/// - four evaluations, the ETDRK4 combinations of the 24 state components (20 each) and the
///   quaternion normalisation (12): 4 x 515 + 480 + 12 = 2552.
///
/// The stroke kinematics (two sine-cosine pairs and some 16 operations per substep) are
/// shared by the lanes of a group and not counted.
pub const FLOP_PER_SUBSTEP: u32 = 2552;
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

/// The constants of one half-stroke's evaluations, shared by all lanes: the parameters
/// that the equations use, with the divisions turned into products once.
struct Ctx {
    /// s of the half-stroke (both wings share it).
    s: f64,
    omega_c: f64,
    /// rho S1 R^4 (kg*m): F_N,t = this C_N phi_dot^2.
    q_t: f64,
    /// c_rot rho S2 R^4 (kg*m): F_N,rot = this alpha_dot |phi_dot|.
    q_rot: f64,
    r_cop: f64,
    z_cop: f64,
    u0: f64,
    h0: f64,
    b_psi: f64,
    inv_j_psi: f64,
    j_phi: f64,
    b_phi: f64,
    inv_8_a2r6: f64,
    mg: f64,
    b_v: f64,
    inv_m: f64,
    j: [f64; 3],
    inv_j: [f64; 3],
}

impl Ctx {
    fn new(p: &Params, half: Half) -> Self {
        let r4 = p.wing_span * p.wing_span * p.wing_span * p.wing_span;
        Ctx {
            s: half.sign(),
            omega_c: 2.0 * PI * p.impedance_filter_hz,
            q_t: p.rho * p.s1 * r4,
            q_rot: p.c_rot * p.rho * p.s2 * r4,
            r_cop: p.r_cop(),
            z_cop: p.z_cop(),
            u0: p.u0,
            h0: p.h0,
            b_psi: p.b_psi,
            inv_j_psi: 1.0 / p.j_psi,
            j_phi: p.j_phi,
            b_phi: p.b_phi,
            inv_8_a2r6: 1.0 / (8.0 * p.a2r6),
            mg: p.m_body * p.g,
            b_v: p.b_v,
            inv_m: 1.0 / p.m_body,
            j: [p.j_roll, p.j_pitch, p.j_yaw],
            inv_j: [1.0 / p.j_roll, 1.0 / p.j_pitch, 1.0 / p.j_yaw],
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

/// [`super::rates`] for all lanes: one branch-free loop over them, written out so that it
/// vectorises. `power` gets each wing's signed stroke power, `[RIGHT, LEFT]`.
#[inline(always)]
fn rates<const L: usize, const FMA: bool>(
    c: &Ctx,
    u: &Inputs<L>,
    st: StrokeKinematics,
    y: &State<L>,
    dy: &mut State<L>,
    power: &mut [[f64; L]; 2],
) {
    for l in 0..L {
        rates_lane::<L, FMA>(c, u, st, y, dy, power, l);
    }
}

/// One lane of [`rates`].
#[inline(always)]
fn rates_lane<const L: usize, const FMA: bool>(
    c: &Ctx,
    u: &Inputs<L>,
    st: StrokeKinematics,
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
    // The stroke-bias filter (§2.1, §6), shared by both wings.
    let dbias = c.omega_c * (u.bias[l] - y[BIAS][l]);
    let ddbias = -c.omega_c * dbias;
    let dphi = dbias + st.dphi;
    let (sin_phi, cos_phi) = sin_cos::<FMA>(y[BIAS][l] + st.phi);
    let geo = WingGeometry { sin_phi, cos_phi, dphi, ddphi: ddbias + st.ddphi, q: c.q_t * dphi * dphi };
    // Both wings, written out (no inner loop, so that the loop over lanes vectorises); their
    // transcendentals side by side, so that even one vehicle's pair shares vector instructions.
    let trig = WING.map(|i| sin_cos::<FMA>(y[i][l]));
    let krot = WING.map(|i| exp::<FMA>(y[i + 2][l] * LN_10));
    let r = wing_lane::<L, FMA>(c, u, &geo, y, dy, l, 0, trig[0], krot[0]);
    let lw = wing_lane::<L, FMA>(c, u, &geo, y, dy, l, 1, trig[1], krot[1]);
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
    let drag = c.b_v * fma(vx, vx, fma(vy, vy, vz * vz)).sqrt();
    let force = |f: f64, r: f64, v: f64, e: f64| fma(-c.mg, r, fma(-drag, v, f + e));
    dy[VEL][l] = fma(force(fx, r20, vx, ex_b), c.inv_m, -fma(oy, vz, -(oz * vy)));
    dy[VEL + 1][l] = fma(force(fy, r21, vy, ey_b), c.inv_m, -fma(oz, vx, -(ox * vz)));
    dy[VEL + 2][l] = fma(force(fz, r22, vz, ez_b), c.inv_m, -fma(ox, vy, -(oy * vx)));
    let ([jx, jy, jz], [ix, iy, iz]) = (c.j, c.inv_j);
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

/// What both wings of a lane share at one instant.
struct WingGeometry {
    sin_phi: f64,
    cos_phi: f64,
    dphi: f64,
    ddphi: f64,
    /// rho S1 R^4 phi_dot^2 (N).
    q: f64,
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
/// its pitch and its stiffness.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn wing_lane<const L: usize, const FMA: bool>(
    c: &Ctx,
    u: &Inputs<L>,
    g: &WingGeometry,
    y: &State<L>,
    dy: &mut State<L>,
    l: usize,
    side: usize,
    (sin_psi, cos_psi): (f64, f64),
    krot: f64,
) -> WingOut {
    let mirror = if side == super::RIGHT { 1.0 } else { -1.0 };
    let s = c.s;
    let i = WING[side];
    let (psi, dpsi, logk, psi0) = (y[i][l], y[i + 1][l], y[i + 2][l], y[i + 3][l]);
    // §2.2-2.3, hover airflow: sin(alpha) = cos(psi), cos(alpha) = -s sin(psi);
    // F_N = rho S1 R^4 C_N phi_dot^2 + c_rot rho S2 R^4 alpha_dot |phi_dot|, alpha_dot = s psi_dot.
    let fma = madd::<FMA>;
    let (sin_a, cos_a) = (cos_psi, -s * sin_psi);
    let normal = fma(g.q * 3.4, sin_a, c.q_rot * s * g.dphi.abs() * dpsi);
    let c2 = fma(2.0 * cos_a, cos_a, -1.0);
    let tangential = if cos_a >= FRAC_1_SQRT_2 { g.q * 0.4 * c2 * c2 } else { 0.0 };
    let lift = fma(normal, cos_a, -(tangential * sin_a));
    let along_t = -s * fma(normal, sin_a, tangential * cos_a);
    // §2.4 and the 10 Hz filters.
    let defl = psi - psi0;
    let dlogk = c.omega_c * (u.log10_krot[side][l] - logk);
    let dpsi0 = c.omega_c * (u.psi0[side][l] - psi0);
    let dk = krot * LN_10 * dlogk;
    dy[i][l] = dpsi;
    dy[i + 1][l] = fma(-c.b_psi, dpsi, fma(-krot, defl, -(s * c.z_cop * normal))) * c.inv_j_psi;
    dy[i + 2][l] = dlogk;
    dy[i + 3][l] = dpsi0;
    // §3.2: centre of pressure and force in right-wing axes, the left one mirrored in y.
    let (sin_phi, cos_phi) = (g.sin_phi, g.cos_phi);
    let z_sin_psi = c.z_cop * sin_psi;
    let cx = fma(c.r_cop, sin_phi, fma(z_sin_psi, cos_phi, c.u0));
    let cy = mirror * fma(-c.r_cop, cos_phi, z_sin_psi * sin_phi);
    let cz = fma(-c.z_cop, cos_psi, c.h0 + c.z_cop);
    let (wx, wy, wz) = (along_t * cos_phi, mirror * along_t * sin_phi, lift);
    WingOut {
        f: [wx, wy, wz],
        t: [fma(cy, wz, -(cz * wy)), fma(cz, wx, -(cx * wz)), fma(cx, wy, -(cy * wx))],
        // §4.
        p_stroke: fma(-c.r_cop, along_t, fma(c.j_phi, g.ddphi, c.b_phi * g.dphi)) * g.dphi,
        p_imp: fma(krot * krot * dk, c.inv_8_a2r6, fma(0.5 * dk * defl, defl, -(krot * defl * dpsi0))).abs(),
    }
}

/// Whether the lane path covers a vehicle under `cmd`: hover airflow and equal splits.
pub(super) fn applies(p: &Params, cmd: &CycleCommand) -> bool {
    p.airflow == Airflow::Hover && cmd.split[0] == cmd.split[1]
}

/// Whether vehicles under `a` and `b` can share a lane group: the same stroke timing.
pub(super) fn share_stroke(a: &CycleCommand, b: &CycleCommand) -> bool {
    a.omega == b.omega && a.split == b.split
}

/// One stroke cycle for up to `L` vehicles, each under its own command and disturbance, as
/// [`super::step_cycle_plain`] does it for each. The caller has validated the commands and
/// checked that the lane path [`applies`] to them and that they [`share_stroke`].
///
/// A lane's arithmetic does not depend on `L` or on the other lanes (no libm, and no
/// operation that the compiler may fuse or reorder), so a vehicle gets the same bits in a
/// group of eight as alone. It does depend on the build that the CPU selects: the AVX-512
/// and the AVX2 builds fuse multiply-adds (one rounding) and agree with each other bit for
/// bit; the portable build does not, and agrees with them to rounding.
pub(super) fn step_group<const L: usize>(
    p: &Params,
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
) {
    match Build::detect() {
        // SAFETY: `detect` found the features that `step_group_avx512` was compiled for.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Build::Avx512 => unsafe { step_group_avx512::<L>(p, group, cmds, dists) },
        // SAFETY: `detect` found the features that `step_group_avx2` was compiled for.
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        Build::Avx2 => unsafe { step_group_avx2::<L>(p, group, cmds, dists) },
        _ => step_group_portable::<L>(p, group, cmds, dists),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
fn step_group_avx512<const L: usize>(
    p: &Params,
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
) {
    step_group_impl::<L, true>(p, group, cmds, dists)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_group_avx2<const L: usize>(
    p: &Params,
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
) {
    step_group_impl::<L, true>(p, group, cmds, dists)
}

/// The build for any CPU. (On CPUs without FMA, `mul_add` would be a slow library call, so
/// this build keeps multiplications and additions apart.)
fn step_group_portable<const L: usize>(
    p: &Params,
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
) {
    step_group_impl::<L, false>(p, group, cmds, dists)
}

#[inline(always)]
fn step_group_impl<const L: usize, const FMA: bool>(
    p: &Params,
    group: &mut [VehicleState],
    cmds: &[CycleCommand],
    dists: &[Disturbance],
) {
    debug_assert!(!group.is_empty() && group.len() <= L && cmds.len() == group.len() && dists.len() == group.len());
    let mut y: State<L> = [[0.0; L]; N];
    for l in 0..L {
        // Unused lanes repeat the last vehicle, so they compute finite numbers.
        let row = super::pack(&group[l.min(group.len() - 1)]);
        for k in 0..N {
            y[k][l] = row[k];
        }
    }
    let inputs = Inputs::<L>::new(cmds, dists);
    let cmd = &cmds[0];
    let stroke = Stroke { amplitude: p.stroke_amplitude, omega: cmd.omega, split: cmd.split[0], bias: 0.0 };
    let period = stroke.period();
    let reversal = stroke.half_duration(Half::Back);
    let lambda = [p.b_omega / p.j_roll, p.b_omega / p.j_pitch, p.b_omega / p.j_yaw];
    let substeps = f64::from(p.substeps_per_cycle);
    let (mut nu, mut na, mut nb, mut nc) = ([[0.0; L]; N], [[0.0; L]; N], [[0.0; L]; N], [[0.0; L]; N]);
    let (mut a, mut b, mut c) = ([[0.0; L]; N], [[0.0; L]; N], [[0.0; L]; N]);
    let (mut pu, mut pa, mut pb, mut pc) = ([[0.0; L]; 2], [[0.0; L]; 2], [[0.0; L]; 2], [[0.0; L]; 2]);
    for (half, t0, t1) in [(Half::Back, 0.0, reversal), (Half::Fore, reversal, period)] {
        if t1 <= t0 {
            continue;
        }
        let ctx = Ctx::new(p, half);
        let n = ((substeps * (t1 - t0) / period).round() as u32).max(1);
        let h = (t1 - t0) / f64::from(n);
        let mut etd = [Etd::new(0.0, h); N];
        for k in 0..3 {
            etd[OMEGA + k] = Etd::new(lambda[k], h);
        }
        // The lane-independent part of each stage: the stroke kinematics at its time.
        let stage = |t: f64| stroke.kinematics_with(half, t - t0, sin_cos::<FMA>);
        let mut s0 = stage(t0);
        for j in 0..n {
            let t = t0 + f64::from(j) * h;
            // The end of one substep is the start of the next: its kinematics are reused.
            let (s1, s2) = (stage(t + 0.5 * h), stage(t + h));
            rates::<L, FMA>(&ctx, &inputs, s0, &y, &mut nu, &mut pu);
            for i in 0..N {
                for l in 0..L {
                    a[i][l] = etd[i].e_half * y[i][l] + etd[i].q * nu[i][l];
                }
            }
            rates::<L, FMA>(&ctx, &inputs, s1, &a, &mut na, &mut pa);
            for i in 0..N {
                for l in 0..L {
                    b[i][l] = etd[i].e_half * y[i][l] + etd[i].q * na[i][l];
                }
            }
            rates::<L, FMA>(&ctx, &inputs, s1, &b, &mut nb, &mut pb);
            for i in 0..N {
                for l in 0..L {
                    c[i][l] = etd[i].e_half * a[i][l] + etd[i].q * (2.0 * nb[i][l] - nu[i][l]);
                }
            }
            rates::<L, FMA>(&ctx, &inputs, s2, &c, &mut nc, &mut pc);
            for i in 0..N {
                let k = &etd[i];
                for l in 0..L {
                    y[i][l] = k.e * y[i][l] + k.f1 * nu[i][l] + 2.0 * k.f2 * (na[i][l] + nb[i][l]) + k.f3 * nc[i][l];
                }
            }
            // §4: the stroke power counts by magnitude, integrated across its sign changes.
            for side in 0..2 {
                for l in 0..L {
                    y[E_STROKE][l] += h * abs_simpson(pu[side][l], 0.5 * (pa[side][l] + pb[side][l]), pc[side][l]);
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
            s0 = s2;
        }
    }
    for (l, state) in group.iter_mut().enumerate() {
        let mut row = [0.0; N];
        for k in 0..N {
            row[k] = y[k][l];
        }
        super::finish_cycle(state, &row, period);
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::trim::trim;

    /// Eight vehicles off the hover orbit, each with a command and a disturbance of its own,
    /// all with one stroke timing.
    fn group(omega_ratio: f64, split: f64) -> (Params, Vec<VehicleState>, Vec<CycleCommand>, Vec<Disturbance>) {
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

    #[test]
    fn the_portable_build_agrees_with_the_one_this_cpu_runs() {
        let (p, states, cmds, dists) = group(0.97, 0.55);
        let (mut native, mut portable) = (states.clone(), states);
        for _ in 0..5 {
            step_group::<LANES>(&p, &mut native, &cmds, &dists);
            step_group_portable::<LANES>(&p, &mut portable, &cmds, &dists);
        }
        for (a, b) in native.iter().zip(&portable) {
            for (x, y) in a.to_array().iter().zip(b.to_array()) {
                assert!((x - y).abs() <= 1e-12 * x.abs().max(1e-3), "{x} {y}");
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_and_avx512_builds_agree_bit_for_bit() {
        if Build::detect() != Build::Avx512 {
            return; // this CPU can run only one of them
        }
        let (p, states, cmds, dists) = group(1.0, 0.5);
        let (mut wide, mut narrow) = (states.clone(), states);
        // SAFETY: the CPU has AVX-512 (checked above), and with it AVX2 and FMA.
        #[allow(unsafe_code)]
        unsafe {
            step_group_avx512::<LANES>(&p, &mut wide, &cmds, &dists);
            step_group_avx2::<LANES>(&p, &mut narrow, &cmds, &dists);
        }
        assert_eq!(wide, narrow);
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
