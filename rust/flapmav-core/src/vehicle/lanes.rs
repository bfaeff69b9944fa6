//! The vehicle step of [`super::step_cycle`], eight vehicles at a time.
//!
//! Same equations, same integrator, same cuts of the cycle, in structure-of-arrays form:
//! every quantity is an array over [`LANES`] vehicles and every operation a branch-free
//! loop over them, with polynomial sine, cosine and exp kernels (fdlibm's, with Cody-Waite
//! range reduction) in place of libm calls, so that the compiler vectorises the whole
//! derivative. The stroke kinematics, which depend only on time, are evaluated once per
//! stage for all lanes. On x86-64 CPUs with AVX-512 the group step is compiled a second
//! time for them and chosen at run time; elsewhere the portable build runs.
//!
//! It covers the common case: hover airflow, no disturbance, one command shared by the
//! whole batch, equal splits on both wings. A test holds it to the plain path within 1e-12.

// The kernel constants are fdlibm's, digit for digit.
#![allow(clippy::excessive_precision)]

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_2_PI, LN_10, PI};

use super::{CycleCommand, Etd, VehicleState, BIAS, E_IMP, E_STROKE, N, OMEGA, POS, QUAT, VEL, WING};
use crate::params::{Airflow, Params};
use crate::stroke::{Half, Stroke};
use crate::wing::FilterTarget;

/// Vehicles per lane group.
pub const LANES: usize = 8;
/// The smallest group worth a lane step: below it, vehicles go one at a time.
pub const MIN_GROUP: usize = 3;
type Lanes = [f64; LANES];
type State = [Lanes; N];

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

/// sin and cos, branch-free (accurate for |x| well below 1e6).
#[inline(always)]
fn sin_cos(x: f64) -> (f64, f64) {
    let k = (x * FRAC_2_PI).round();
    let r = (x - k * PIO2_1) - k * PIO2_1T;
    let z = r * r;
    let sr = r + r * z * (S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])))));
    let w = z * z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5])))));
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
fn exp(x: f64) -> f64 {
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
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let f = &INV_FACT;
    let hi = f[8] + r * (f[9] + r * (f[10] + r * (f[11] + r * (f[12] + r * f[13]))));
    let p = f[0] + r * (f[1] + r * (f[2] + r * (f[3] + r * (f[4] + r * (f[5] + r * (f[6] + r * (f[7] + r * hi)))))));
    p * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

/// The lane-independent part of one stage: the stroke kinematics at its time.
#[derive(Clone, Copy)]
struct Stage {
    phi: f64,
    dphi: f64,
    ddphi: f64,
}

/// The constants of one half-stroke's evaluations.
struct Ctx {
    p: Params,
    bias_cmd: f64,
    targets: [FilterTarget; 2],
    omega_c: f64,
    /// s of the half-stroke (both wings share it).
    s: f64,
}

/// One lane of [`super::rates`]; written out so that the loop over lanes vectorises.
#[inline(always)]
fn rates_lane(c: &Ctx, st: Stage, y: &State, dy: &mut State, l: usize) {
    let p = &c.p;
    let r4 = p.wing_span * p.wing_span * p.wing_span * p.wing_span;
    let q_t = p.rho * p.s1 * r4;
    let q_rot = p.c_rot * p.rho * p.s2 * r4;
    let s = c.s;
    let (qw, qx, qy, qz) = (y[QUAT][l], y[QUAT + 1][l], y[QUAT + 2][l], y[QUAT + 3][l]);
    let inv = 1.0 / (qw * qw + qx * qx + qy * qy + qz * qz).sqrt();
    let (w, x, yy, z) = (qw * inv, qx * inv, qy * inv, qz * inv);
    let r00 = 1.0 - 2.0 * (yy * yy + z * z);
    let r01 = 2.0 * (x * yy - w * z);
    let r02 = 2.0 * (x * z + w * yy);
    let r10 = 2.0 * (x * yy + w * z);
    let r11 = 1.0 - 2.0 * (x * x + z * z);
    let r12 = 2.0 * (yy * z - w * x);
    let r20 = 2.0 * (x * z - w * yy);
    let r21 = 2.0 * (yy * z + w * x);
    let r22 = 1.0 - 2.0 * (x * x + yy * yy);
    let (vx, vy, vz) = (y[VEL][l], y[VEL + 1][l], y[VEL + 2][l]);
    let (ox, oy, oz) = (y[OMEGA][l], y[OMEGA + 1][l], y[OMEGA + 2][l]);
    let dbias = c.omega_c * (c.bias_cmd - y[BIAS][l]);
    let ddbias = -c.omega_c * dbias;
    let phi = y[BIAS][l] + st.phi;
    let dphi = dbias + st.dphi;
    let ddphi = ddbias + st.ddphi;
    let (sin_phi, cos_phi) = sin_cos(phi);
    let q = q_t * dphi * dphi;
    let rot = q_rot * s * dphi.abs();
    // Both wings, written out (no inner loop, so that the loop over lanes vectorises).
    let geo = WingGeometry { sin_phi, cos_phi, dphi, ddphi, q, rot };
    let r = wing_lane(c, &geo, y, dy, l, 0, 1.0);
    let lw = wing_lane(c, &geo, y, dy, l, 1, -1.0);
    let (fx, fy, fz) = (r.f[0] + lw.f[0], r.f[1] + lw.f[1], r.f[2] + lw.f[2]);
    let (tx, ty, tz) = (r.t[0] + lw.t[0], r.t[1] + lw.t[1], r.t[2] + lw.t[2]);
    let (p_stroke, p_imp) = (r.p_stroke + lw.p_stroke, r.p_imp + lw.p_imp);
    dy[E_STROKE][l] = p_stroke;
    dy[E_IMP][l] = p_imp;
    // §3.3.
    let mg = p.m_body * p.g;
    let drag = p.b_v * (vx * vx + vy * vy + vz * vz).sqrt();
    let m = p.m_body;
    dy[VEL][l] = (fx - mg * r20 - drag * vx) / m - (oy * vz - oz * vy);
    dy[VEL + 1][l] = (fy - mg * r21 - drag * vy) / m - (oz * vx - ox * vz);
    dy[VEL + 2][l] = (fz - mg * r22 - drag * vz) / m - (ox * vy - oy * vx);
    let (jx, jy, jz) = (p.j_roll, p.j_pitch, p.j_yaw);
    dy[OMEGA][l] = (tx - (oy * jz * oz - oz * jy * oy)) / jx;
    dy[OMEGA + 1][l] = (ty - (oz * jx * ox - ox * jz * oz)) / jy;
    dy[OMEGA + 2][l] = (tz - (ox * jy * oy - oy * jx * ox)) / jz;
    dy[POS][l] = r00 * vx + r01 * vy + r02 * vz;
    dy[POS + 1][l] = r10 * vx + r11 * vy + r12 * vz;
    dy[POS + 2][l] = r20 * vx + r21 * vy + r22 * vz;
    dy[QUAT][l] = 0.5 * (-qx * ox - qy * oy - qz * oz);
    dy[QUAT + 1][l] = 0.5 * (qw * ox + qy * oz - qz * oy);
    dy[QUAT + 2][l] = 0.5 * (qw * oy - qx * oz + qz * ox);
    dy[QUAT + 3][l] = 0.5 * (qw * oz + qx * oy - qy * ox);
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
    /// c_rot rho S2 R^4 s |phi_dot| (N*s/rad).
    rot: f64,
}

/// What one wing adds to its lane: force and torque about the centre of mass (body axes)
/// and its powers.
struct WingOut {
    f: [f64; 3],
    t: [f64; 3],
    p_stroke: f64,
    p_imp: f64,
}

/// One wing of one lane (`mirror` = 1 for the right wing, -1 for the left).
#[inline(always)]
fn wing_lane(c: &Ctx, g: &WingGeometry, y: &State, dy: &mut State, l: usize, side: usize, mirror: f64) -> WingOut {
    let p = &c.p;
    let (r_cop, z_cop) = (p.r_cop_per_span * p.wing_span, p.z_cop_per_span * p.wing_span);
    let s = c.s;
    let i = WING[side];
    let (psi, dpsi, logk, psi0) = (y[i][l], y[i + 1][l], y[i + 2][l], y[i + 3][l]);
    let (sin_psi, cos_psi) = sin_cos(psi);
    // §2.2-2.3, hover airflow: sin(alpha) = cos(psi), cos(alpha) = -s sin(psi).
    let (sin_a, cos_a) = (cos_psi, -s * sin_psi);
    let normal = g.q * 3.4 * sin_a + g.rot * dpsi;
    let c2 = 2.0 * cos_a * cos_a - 1.0;
    let tangential = if cos_a >= FRAC_1_SQRT_2 { g.q * 0.4 * c2 * c2 } else { 0.0 };
    let lift = normal * cos_a - tangential * sin_a;
    let along_t = -s * (normal * sin_a + tangential * cos_a);
    // §2.4 and the 10 Hz filters.
    let krot = exp(logk * LN_10);
    let defl = psi - psi0;
    let dlogk = c.omega_c * (c.targets[side].log10_krot - logk);
    let dpsi0 = c.omega_c * (c.targets[side].psi0 - psi0);
    let dk = krot * LN_10 * dlogk;
    dy[i][l] = dpsi;
    dy[i + 1][l] = (-p.b_psi * dpsi - krot * defl - s * z_cop * normal) / p.j_psi;
    dy[i + 2][l] = dlogk;
    dy[i + 3][l] = dpsi0;
    // §3.2: centre of pressure and force in right-wing axes, the left one mirrored in y.
    let (sin_phi, cos_phi) = (g.sin_phi, g.cos_phi);
    let cx = p.u0 + r_cop * sin_phi + z_cop * sin_psi * cos_phi;
    let cy = mirror * (-r_cop * cos_phi + z_cop * sin_psi * sin_phi);
    let cz = p.h0 + z_cop - z_cop * cos_psi;
    let (wx, wy, wz) = (along_t * cos_phi, mirror * along_t * sin_phi, lift);
    WingOut {
        f: [wx, wy, wz],
        t: [cy * wz - cz * wy, cz * wx - cx * wz, cx * wy - cy * wx],
        // §4.
        p_stroke: ((-r_cop * along_t + p.j_phi * g.ddphi + p.b_phi * g.dphi) * g.dphi).abs(),
        p_imp: (krot * krot * dk / (8.0 * p.a2r6) + 0.5 * dk * defl * defl - krot * defl * dpsi0).abs(),
    }
}

/// Whether the lane path covers this step.
pub(super) fn applies(p: &Params, cmd: &CycleCommand) -> bool {
    p.airflow == Airflow::Hover && cmd.split[0] == cmd.split[1]
}

/// One stroke cycle of `cmd` for up to [`LANES`] vehicles, as [`super::step_cycle`] does it
/// for each; the caller has checked [`applies`] and the command.
pub(super) fn step_group(p: &Params, group: &mut [VehicleState], cmd: &CycleCommand) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq") {
        // SAFETY: the CPU has the features that `step_group_avx512` was compiled for.
        #[allow(unsafe_code)]
        unsafe {
            return step_group_avx512(p, group, cmd);
        }
    }
    step_group_portable(p, group, cmd)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
fn step_group_avx512(p: &Params, group: &mut [VehicleState], cmd: &CycleCommand) {
    step_group_impl(p, group, cmd)
}

fn step_group_portable(p: &Params, group: &mut [VehicleState], cmd: &CycleCommand) {
    step_group_impl(p, group, cmd)
}

#[inline(always)]
fn step_group_impl(p: &Params, group: &mut [VehicleState], cmd: &CycleCommand) {
    let mut y: State = [[0.0; LANES]; N];
    for l in 0..LANES {
        // Unused lanes repeat the last vehicle, so they compute finite numbers.
        let row = super::pack(&group[l.min(group.len() - 1)]);
        for k in 0..N {
            y[k][l] = row[k];
        }
    }
    let stroke = Stroke { amplitude: p.stroke_amplitude, omega: cmd.omega, split: cmd.split[0], bias: 0.0 };
    let period = stroke.period();
    let reversal = stroke.half_duration(Half::Back);
    let lambda = [p.b_omega / p.j_roll, p.b_omega / p.j_pitch, p.b_omega / p.j_yaw];
    let targets = cmd.impedance.each_ref().map(FilterTarget::from);
    let substeps = f64::from(p.substeps_per_cycle);
    let (mut nu, mut na, mut nb, mut nc) = ([[0.0; LANES]; N], [[0.0; LANES]; N], [[0.0; LANES]; N], [[0.0; LANES]; N]);
    let (mut a, mut b, mut c) = ([[0.0; LANES]; N], [[0.0; LANES]; N], [[0.0; LANES]; N]);
    for (half, t0, t1) in [(Half::Back, 0.0, reversal), (Half::Fore, reversal, period)] {
        if t1 <= t0 {
            continue;
        }
        let ctx = Ctx {
            p: p.clone(),
            bias_cmd: cmd.bias,
            targets,
            omega_c: 2.0 * PI * p.impedance_filter_hz,
            s: half.sign(),
        };
        let n = ((substeps * (t1 - t0) / period).round() as u32).max(1);
        let h = (t1 - t0) / f64::from(n);
        let mut etd = [Etd::new(0.0, h); N];
        for k in 0..3 {
            etd[OMEGA + k] = Etd::new(lambda[k], h);
        }
        let stage = |t: f64| {
            let k = stroke.kinematics(half, t - t0);
            Stage { phi: k.phi, dphi: k.dphi, ddphi: k.ddphi }
        };
        for j in 0..n {
            let t = t0 + f64::from(j) * h;
            let (s0, s1, s2) = (stage(t), stage(t + 0.5 * h), stage(t + h));
            for l in 0..LANES {
                rates_lane(&ctx, s0, &y, &mut nu, l);
            }
            for i in 0..N {
                for l in 0..LANES {
                    a[i][l] = etd[i].e_half * y[i][l] + etd[i].q * nu[i][l];
                }
            }
            for l in 0..LANES {
                rates_lane(&ctx, s1, &a, &mut na, l);
            }
            for i in 0..N {
                for l in 0..LANES {
                    b[i][l] = etd[i].e_half * y[i][l] + etd[i].q * na[i][l];
                }
            }
            for l in 0..LANES {
                rates_lane(&ctx, s1, &b, &mut nb, l);
            }
            for i in 0..N {
                for l in 0..LANES {
                    c[i][l] = etd[i].e_half * a[i][l] + etd[i].q * (2.0 * nb[i][l] - nu[i][l]);
                }
            }
            for l in 0..LANES {
                rates_lane(&ctx, s2, &c, &mut nc, l);
            }
            for i in 0..N {
                let k = &etd[i];
                for l in 0..LANES {
                    y[i][l] = k.e * y[i][l] + k.f1 * nu[i][l] + 2.0 * k.f2 * (na[i][l] + nb[i][l]) + k.f3 * nc[i][l];
                }
            }
            for l in 0..LANES {
                let norm = (y[QUAT][l] * y[QUAT][l]
                    + y[QUAT + 1][l] * y[QUAT + 1][l]
                    + y[QUAT + 2][l] * y[QUAT + 2][l]
                    + y[QUAT + 3][l] * y[QUAT + 3][l])
                    .sqrt();
                for q in &mut y[QUAT..QUAT + 4] {
                    q[l] /= norm;
                }
            }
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
    use super::*;
    use crate::trim::trim;
    use crate::vehicle::{step_batch, Stepper};

    fn batch(n: usize) -> (Params, f64, Vec<VehicleState>) {
        let p = Params::default();
        let k = trim(&p).unwrap().k_op;
        let start = VehicleState::hovering(&p, k).unwrap();
        let states = (0..n)
            .map(|i| {
                let mut s = start.clone();
                let f = i as f64;
                s.position.x += 1e-3 * f;
                s.velocity.z += 0.01 * f;
                s.rates.y += 0.05 * f;
                s.rates.x += 0.01 * f; // an asymmetric start: roll and yaw are excited
                s.wings[0].psi += 0.01 * f;
                s
            })
            .collect();
        (p, k, states)
    }

    #[test]
    fn the_lane_path_equals_the_plain_path_to_1e_12() {
        let (p, k, states) = batch(11); // a full group and a partial one
        for cmd in [
            CycleCommand::symmetric(0.8 * k, 0.1, p.stroke_omega * 1.03, 0.45, 0.05),
            CycleCommand::symmetric(k, -0.2, p.stroke_omega, 0.5, -0.1),
        ] {
            let (mut plain, mut fast) = (states.clone(), states.clone());
            step_batch(&p, &mut plain, &cmd, 5, 1, Stepper::Plain).unwrap();
            step_batch(&p, &mut fast, &cmd, 5, 2, Stepper::Lanes).unwrap();
            for (a, b) in plain.iter().zip(&fast) {
                for (x, y) in a.to_array().iter().zip(b.to_array()) {
                    assert!((x - y).abs() <= 1e-12 * x.abs().max(1e-3), "{x} {y}");
                }
                assert_eq!(a.time, b.time);
                assert!((a.mean_velocity - b.mean_velocity).norm() <= 1e-12 * a.mean_velocity.norm().max(1e-3));
            }
        }
    }

    #[test]
    fn the_lane_path_does_not_depend_on_the_batch_size_or_threads() {
        let (p, k, states) = batch(19);
        let cmd = CycleCommand::symmetric(k, 0.0, p.stroke_omega, 0.5, 0.0);
        let run = |states: &[VehicleState], threads| {
            let mut s = states.to_vec();
            step_batch(&p, &mut s, &cmd, 2, threads, Stepper::Lanes).unwrap();
            s
        };
        let one = run(&states, 1);
        assert_eq!(run(&states, 2), one);
        assert_eq!(run(&states, 3), one);
        // In a batch of another size whose groups all take the lane path: bit for bit.
        assert_eq!(run(&states[5..], 2), one[5..].to_vec());
        // Alone it takes the plain path: the same to rounding.
        let alone = run(&states[13..14], 1);
        for (x, y) in alone[0].to_array().iter().zip(one[13].to_array()) {
            assert!((x - y).abs() <= 1e-12 * x.abs().max(1e-3));
        }
    }

    #[test]
    fn the_kernels_match_libm() {
        for i in -2000..=2000 {
            let x = f64::from(i) * 0.00731 + 1e-3;
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() <= 2.0 * f64::EPSILON, "sin {x}");
            assert!((c - x.cos()).abs() <= 2.0 * f64::EPSILON, "cos {x}");
            let e = x * 0.5;
            assert!((exp(e) / e.exp() - 1.0).abs() <= 4.0 * f64::EPSILON, "exp {e}");
        }
    }
}
