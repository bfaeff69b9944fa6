//! The energy model (MODEL.md §4): stroke power and impedance-actuator power of one wing.
//! Negative work is not recovered, so both powers count by magnitude.

use serde::{Deserialize, Serialize};

use crate::params::Params;

/// Stroke torque tau_phi = -r_CoP F_t + J_phi phi_ddot + b_phi phi_dot (§4), N*m, where F_t
/// is the aerodynamic force along e_t. In hover airflow F_t = -s F_D, so this is §4's
/// s r_CoP F_D + J_phi phi_ddot + b_phi phi_dot.
pub fn stroke_torque(p: &Params, along_t: f64, dphi: f64, ddphi: f64) -> f64 {
    -p.r_cop() * along_t + p.j_phi * ddphi + p.b_phi * dphi
}

/// tau_phi phi_dot (§4), W: the stroke power P_phi = |tau_phi phi_dot| before its magnitude
/// is taken, which the integrators need to find where it changes sign (see [`abs_simpson`]).
pub fn signed_stroke_power(p: &Params, along_t: f64, dphi: f64, ddphi: f64) -> f64 {
    stroke_torque(p, along_t, dphi, ddphi) * dphi
}

/// The integral over [0, 1] of |q|, for the quadratic q through (0, `a`), (1/2, `m`) and
/// (1, `b`): how a step of RK4 integrates a power that counts by magnitude (§4), with `a`,
/// `m` and `b` the power at the step's start, middle (the mean of the two middle stages)
/// and end. Where q keeps its sign this is RK4's own weighting, |a + 4 m + b| / 6; where it
/// changes sign inside the step, the pieces between its roots are integrated exactly, so
/// the kink of |P| there does not cost the quadrature its order (a plain RK4 of |P| loses
/// it, and the stroke power then converges at third order while lift and thrust converge
/// at fourth).
#[inline]
pub fn abs_simpson(a: f64, m: f64, b: f64) -> f64 {
    // q(s) = c0 + c1 s + c2 s^2, and its integral from 0, Q(s).
    let (c0, c1, c2) = (a, 4.0 * m - 3.0 * a - b, 2.0 * (a + b) - 4.0 * m);
    let integral = |s: f64| s * (c0 + s * (0.5 * c1 + s * (c2 / 3.0)));
    // The roots of q, clamped into [0, 1] (a root outside makes an empty piece).
    let scale = a.abs().max(m.abs()).max(b.abs());
    let (mut r1, mut r2) = (1.0, 1.0);
    if c2.abs() > 1e-12 * scale {
        let disc = c1 * c1 - 4.0 * c2 * c0;
        if disc > 0.0 {
            let q = -0.5 * (c1 + disc.sqrt().copysign(c1));
            (r1, r2) = (q / c2, if q != 0.0 { c0 / q } else { 1.0 });
        }
    } else if c1 != 0.0 {
        r1 = -c0 / c1;
    }
    let (lo, hi) = (r1.clamp(0.0, 1.0), r2.clamp(0.0, 1.0));
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    let (q_lo, q_hi) = (integral(lo), integral(hi));
    q_lo.abs() + (q_hi - q_lo).abs() + (integral(1.0) - q_hi).abs()
}

/// Impedance-actuator power |P_IM| (§4), W, with
/// P_IM = k^2 k_dot / (8 A^2 R^6) + 1/2 k_dot (psi - psi0)^2 - k (psi - psi0) psi0_dot.
/// `deflection` is psi - psi0; `dkrot` and `dpsi0` come from the impedance filter (§2.4).
pub fn impedance_power(p: &Params, krot: f64, dkrot: f64, deflection: f64, dpsi0: f64) -> f64 {
    (krot * krot * dkrot / (8.0 * p.a2r6) + 0.5 * dkrot * deflection * deflection - krot * deflection * dpsi0).abs()
}

/// tau_psi psi_dot (§4, E_psi), W, signed: the power of an active pitch actuator that
/// replaces the spring and moves the wing through the same pitch profile (thesis §6.4,
/// eq. 6.13). With the spring removed and the aerodynamic and inertial torques kept, the
/// pitch equation (§2.4) needs tau_psi = J_psi psi_ddot + b_psi psi_dot + s z_CoP F_N,
/// which along the spring's own motion is the spring's torque, tau_psi = -k_rot (psi - psi0)
/// (`deflection` = psi - psi0). E_psi counts it by magnitude, like the stroke power: negative
/// work is not recovered.
pub fn pitch_power_signed(krot: f64, deflection: f64, dpsi: f64) -> f64 {
    -krot * deflection * dpsi
}

/// The signed powers (W) of the readings of the active-pitch energy that the thesis's
/// eq. 6.13 could mean, along the wing's passive pitch motion (§2.4:
/// J_psi psi_ddot = -b_psi psi_dot - k_rot (psi - psi0) + tau_aero, tau_aero = -s z_CoP F_N):
/// `[spring, spring and damper, aerodynamic, inertial]`, the torque of each times psi_dot.
/// - spring: -k_rot (psi - psi0), an actuator in the spring's place ([`pitch_power_signed`],
///   E_psi's own);
/// - spring and damper: -k_rot (psi - psi0) - b_psi psi_dot, one in place of the whole joint;
/// - aerodynamic: tau_aero, the air's torque on the wing about its spar;
/// - inertial: J_psi psi_ddot, what the wing's own pitch inertia takes.
///
/// By the pitch equation, aerodynamic = inertial - (spring and damper); the readings differ
/// in what they count by magnitude.
pub fn pitch_powers(p: &Params, krot: f64, deflection: f64, dpsi: f64, ddpsi: f64) -> [f64; PITCH_CHANNELS] {
    let spring = pitch_power_signed(krot, deflection, dpsi);
    let joint = spring - p.b_psi * dpsi * dpsi;
    let inertial = p.j_psi * ddpsi * dpsi;
    [spring, joint, inertial - joint, inertial]
}

/// The number of signed powers of [`pitch_powers`].
pub const PITCH_CHANNELS: usize = 4;

/// The readings of the active-pitch energy over a flight or a cycle (J, both wings): each
/// channel of [`pitch_powers`] integrated by magnitude (negative work not recovered, as the
/// stroke power is, §4), and the spring's also with its negative work recovered (net) and
/// with it free (positive work only). `spring_J` is E_psi itself.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PitchReadings {
    /// The integral of |tau_spring psi_dot|: E_psi, the default reading.
    pub spring_J: f64,
    /// The integral of max(tau_spring psi_dot, 0): negative work costs nothing.
    pub spring_positive_J: f64,
    /// The integral of tau_spring psi_dot: negative work is recovered in full.
    pub spring_net_J: f64,
    /// The integral of |(tau_spring - b_psi psi_dot) psi_dot|: the damper replaced too.
    pub spring_damper_J: f64,
    /// The integral of |tau_aero psi_dot|.
    pub aero_J: f64,
    /// The integral of |J_psi psi_ddot psi_dot|.
    pub inertial_J: f64,
}

impl PitchReadings {
    /// The readings of one step from the integrals of its channels by magnitude (`abs`, in
    /// the order of [`pitch_powers`]) and of the spring's channel signed (`spring_net`).
    pub fn from_integrals(abs: [f64; PITCH_CHANNELS], spring_net: f64) -> Self {
        PitchReadings {
            spring_J: abs[0],
            spring_positive_J: 0.5 * (abs[0] + spring_net),
            spring_net_J: spring_net,
            spring_damper_J: abs[1],
            aero_J: abs[2],
            inertial_J: abs[3],
        }
    }

    /// The sum of two readings (of two steps, or of a flight so far and a cycle).
    pub fn add(&self, o: &Self) -> Self {
        PitchReadings {
            spring_J: self.spring_J + o.spring_J,
            spring_positive_J: self.spring_positive_J + o.spring_positive_J,
            spring_net_J: self.spring_net_J + o.spring_net_J,
            spring_damper_J: self.spring_damper_J + o.spring_damper_J,
            aero_J: self.aero_J + o.aero_J,
            inertial_J: self.inertial_J + o.inertial_J,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_active_pitch_power_is_the_spring_torque_times_the_pitch_rate() {
        // By hand: a wing 0.1 rad behind a 4e-3 N*m/rad spring's equilibrium, pitching at
        // 2 rad/s: tau_psi = -4e-3 (0 - 0.1) = 4e-4 N*m, and tau_psi psi_dot = 8e-4 W.
        assert!((pitch_power_signed(4e-3, -0.1, 2.0) - 8e-4).abs() < 1e-18);
        // A wing whose pitch is held (psi_dot = 0) costs nothing, however hard it is pushed.
        assert_eq!(pitch_power_signed(4e-3, 0.3, 0.0), 0.0);
    }

    #[test]
    fn the_pitch_readings_powers_follow_the_pitch_equation_by_hand() {
        let p = Params::default();
        // The wing of the test above, accelerating its pitch at 100 rad/s^2.
        let [spring, joint, aero, inertial] = pitch_powers(&p, 4e-3, -0.1, 2.0, 100.0);
        assert!((spring - 8e-4).abs() < 1e-18);
        // The damper's torque -b_psi psi_dot = -1e-5 N*m takes 2e-5 W more.
        assert!((joint - (8e-4 - p.b_psi * 4.0)).abs() < 1e-18);
        assert!((inertial - p.j_psi * 200.0).abs() < 1e-18);
        // tau_aero = J psi_ddot + b psi_dot + k (psi - psi0): the pitch equation (§2.4).
        let tau_aero = p.j_psi * 100.0 + p.b_psi * 2.0 + 4e-3 * -0.1;
        assert!((aero - tau_aero * 2.0).abs() < 1e-18);
        // From the integrals: positive work is the mean of the magnitude and the net.
        let r = PitchReadings::from_integrals([3.0, 4.0, 5.0, 6.0], 1.0);
        assert_eq!((r.spring_J, r.spring_positive_J, r.spring_net_J), (3.0, 2.0, 1.0));
        assert_eq!((r.spring_damper_J, r.aero_J, r.inertial_J), (4.0, 5.0, 6.0));
        assert_eq!(r.add(&r).aero_J, 10.0);
    }

    #[test]
    fn abs_simpson_is_simpson_where_the_sign_holds_and_exact_on_a_quadratic_that_changes_it() {
        // No sign change: RK4's own weights.
        assert!((abs_simpson(1.0, 2.0, 3.0) - 2.0).abs() < 1e-15);
        assert!((abs_simpson(-1.0, -2.0, -3.0) - 2.0).abs() < 1e-15);
        // q = s - 1/3 (linear): |q| integrates to (1/3)^2 / 2 + (2/3)^2 / 2 = 5/18.
        assert!((abs_simpson(-1.0 / 3.0, 1.0 / 6.0, 2.0 / 3.0) - 5.0 / 18.0).abs() < 1e-15);
        // q = (s - 0.2)(s - 0.7): two roots; the exact integral of |q| over [0, 1].
        let q = |s: f64| (s - 0.2) * (s - 0.7);
        let big_q = |s: f64| s * s * s / 3.0 - 0.45 * s * s + 0.14 * s;
        let exact = (big_q(0.2) - big_q(0.0)).abs() + (big_q(0.7) - big_q(0.2)).abs() + (big_q(1.0) - big_q(0.7)).abs();
        assert!((abs_simpson(q(0.0), q(0.5), q(1.0)) - exact).abs() < 1e-15);
        // A double root touches zero without changing sign.
        assert!((abs_simpson(0.25, 0.0, 0.25) - 1.0 / 12.0).abs() < 1e-15);
        assert_eq!(abs_simpson(0.0, 0.0, 0.0), 0.0);
    }

    /// The integral of |f| over [0, 1] in n steps: by abs_simpson, and by RK4's plain
    /// weights applied to |f| (how the stroke power was integrated before).
    fn quadratures(f: impl Fn(f64) -> f64, n: u32) -> (f64, f64) {
        let h = 1.0 / f64::from(n);
        let (mut rooted, mut plain) = (0.0, 0.0);
        for j in 0..n {
            let t = f64::from(j) * h;
            let (a, m, b) = (f(t), f(t + 0.5 * h), f(t + h));
            rooted += h * abs_simpson(a, m, b);
            plain += h / 6.0 * (a.abs() + 4.0 * m.abs() + b.abs());
        }
        (rooted, plain)
    }

    #[test]
    fn a_power_that_changes_sign_many_times_is_integrated_to_the_fourth_order() {
        // 29 sign changes in [0, 1], none on the step grid.
        let f = |t: f64| (2.0 * std::f64::consts::PI * 14.6 * t + 0.4).sin() + 0.3 * (5.0 * t).cos();
        let (exact, _) = quadratures(f, 200_000);
        let err = |n| {
            let (rooted, plain) = quadratures(f, n);
            ((rooted - exact).abs(), (plain - exact).abs())
        };
        let ((r1, p1), (r2, p2)) = (err(160), err(320));
        assert!(r1 / r2 > 10.0, "abs_simpson converges at about fourth order: {r1:e} -> {r2:e}");
        // The plain weights err by an order of magnitude more at the same steps.
        assert!(r1 < 0.1 * p1 && r2 < 0.1 * p2, "{r1:e}, {r2:e} against {p1:e}, {p2:e}");
    }

    #[test]
    fn a_held_impedance_costs_nothing() {
        let p = Params::default();
        assert_eq!(impedance_power(&p, 5e-3, 0.0, 0.3, 0.0), 0.0);
    }

    #[test]
    fn negative_work_counts_as_positive_power() {
        let p = Params::default();
        // Decelerating the wing at a reversal: inertia alone, the torque opposes the motion.
        // Its work rate is negative; the power that counts is its magnitude.
        let braking = signed_stroke_power(&p, 0.0, 10.0, -1e5);
        assert!((braking + p.j_phi * 1e5 * 10.0 - p.b_phi * 100.0).abs() < 1e-12);
        assert!(braking < 0.0 && (abs_simpson(braking, braking, braking) + braking).abs() < 1e-15);
    }

    #[test]
    fn stiffening_costs_the_muscle_spring_term() {
        let p = Params::default();
        let pw = impedance_power(&p, 1e-2, 2e-2, 0.0, 0.0);
        assert!((pw - 1e-4 * 2e-2 / (8.0 * p.a2r6)).abs() < 1e-18);
    }
}
