//! The energy model (MODEL.md §4): stroke power and impedance-actuator power of one wing.
//! Negative work is not recovered, so both powers count by magnitude.

use crate::params::Params;

/// Stroke torque tau_phi = -r_CoP F_t + J_phi phi_ddot + b_phi phi_dot (§4), N*m, where F_t
/// is the aerodynamic force along e_t. In hover airflow F_t = -s F_D, so this is §4's
/// s r_CoP F_D + J_phi phi_ddot + b_phi phi_dot.
pub fn stroke_torque(p: &Params, along_t: f64, dphi: f64, ddphi: f64) -> f64 {
    -p.r_cop() * along_t + p.j_phi * ddphi + p.b_phi * dphi
}

/// Stroke power P_phi = |tau_phi phi_dot| (§4), W.
pub fn stroke_power(p: &Params, along_t: f64, dphi: f64, ddphi: f64) -> f64 {
    (stroke_torque(p, along_t, dphi, ddphi) * dphi).abs()
}

/// Impedance-actuator power |P_IM| (§4), W, with
/// P_IM = k^2 k_dot / (8 A^2 R^6) + 1/2 k_dot (psi - psi0)^2 - k (psi - psi0) psi0_dot.
/// `deflection` is psi - psi0; `dkrot` and `dpsi0` come from the impedance filter (§2.4).
pub fn impedance_power(p: &Params, krot: f64, dkrot: f64, deflection: f64, dpsi0: f64) -> f64 {
    (krot * krot * dkrot / (8.0 * p.a2r6) + 0.5 * dkrot * deflection * deflection - krot * deflection * dpsi0).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_impedance_costs_nothing() {
        let p = Params::default();
        assert_eq!(impedance_power(&p, 5e-3, 0.0, 0.3, 0.0), 0.0);
    }

    #[test]
    fn negative_work_counts_as_positive_power() {
        let p = Params::default();
        // Decelerating the wing at a reversal: inertia alone, the torque opposes the motion.
        let braking = stroke_power(&p, 0.0, 10.0, -1e5);
        assert!((braking - p.j_phi * 1e5 * 10.0 + p.b_phi * 100.0).abs() < 1e-12);
        assert!(braking > 0.0);
    }

    #[test]
    fn stiffening_costs_the_muscle_spring_term() {
        let p = Params::default();
        let pw = impedance_power(&p, 1e-2, 2e-2, 0.0, 0.0);
        assert!((pw - 1e-4 * 2e-2 / (8.0 * p.a2r6)).abs() < 1e-18);
    }
}
