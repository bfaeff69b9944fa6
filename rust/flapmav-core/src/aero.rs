//! Quasi-steady blade-element aerodynamics of one wing (MODEL.md §2.2, §2.3), in hover
//! airflow: the air moves over the wing only through its flapping.
//!
//! Small pure functions; the forces are those on the whole wing, acting at the centre of
//! pressure.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use crate::params::Params;

/// Angle of attack alpha = pi/2 + s psi (§2.2), with s = sign(phi_dot). In [0, pi] while
/// |psi| <= pi/2, which the aerodynamic restoring torque keeps.
pub fn angle_of_attack(psi: f64, s: f64) -> f64 {
    FRAC_PI_2 + s * psi
}

/// Normal-force coefficient C_N(alpha) = 3.4 sin(alpha) (§2.3, Dickinson's fit).
pub fn normal_coefficient(alpha: f64) -> f64 {
    3.4 * alpha.sin()
}

/// Tangential-force coefficient C_T(alpha) = 0.4 cos^2(2 alpha) on [0, pi/4], 0 elsewhere
/// (§2.3). It joins zero smoothly: both the value and the slope vanish at pi/4.
pub fn tangential_coefficient(alpha: f64) -> f64 {
    if (0.0..=FRAC_PI_4).contains(&alpha) {
        let c = (2.0 * alpha).cos();
        0.4 * c * c
    } else {
        0.0
    }
}

/// The aerodynamic force on one wing at one instant (§2.3), all in N.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BladeForces {
    /// Angle of attack alpha (rad).
    pub alpha: f64,
    /// Total normal force F_N = F_N,t + F_N,rot, positive on the wing's pressure side.
    pub normal: f64,
    /// Lift F_Z = F_N cos(alpha) - F_T sin(alpha), along the body's z.
    pub lift: f64,
    /// Drag F_D = F_N sin(alpha) + F_T cos(alpha): a magnitude that opposes the stroke
    /// motion, acting along -s e_t.
    pub drag: f64,
}

/// The forces of §2.3 for pitch `psi`, pitch rate `dpsi`, stroke rate `dphi` and
/// s = sign(phi_dot).
pub fn blade_forces(p: &Params, psi: f64, dpsi: f64, dphi: f64, s: f64) -> BladeForces {
    let alpha = angle_of_attack(psi, s);
    let (sin_a, cos_a) = alpha.sin_cos();
    let r4 = p.wing_span.powi(4);
    let q = p.rho * p.s1 * r4 * dphi * dphi;
    // F_N,rot = c_rot rho S2 R^4 alpha_dot |phi_dot|, with alpha_dot = s psi_dot.
    let normal =
        q * normal_coefficient(alpha) + p.c_rot * p.rho * p.s2 * r4 * s * dpsi * dphi.abs();
    let tangential = q * tangential_coefficient(alpha);
    BladeForces {
        alpha,
        normal,
        lift: normal * cos_a - tangential * sin_a,
        drag: normal * sin_a + tangential * cos_a,
    }
}

/// Forward force F_X = -s F_D cos(phi) (§2.3), in body x.
pub fn forward_force(drag: f64, s: f64, phi: f64) -> f64 {
    -s * drag * phi.cos()
}

/// Outward force F_Y = s F_D sin(phi) (§2.3): away from the body's mid-plane, toward the
/// wing's own side.
pub fn outward_force(drag: f64, s: f64, phi: f64) -> f64 {
    s * drag * phi.sin()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_match_the_fits() {
        assert!((normal_coefficient(FRAC_PI_2) - 3.4).abs() < 1e-15);
        assert!((tangential_coefficient(0.0) - 0.4).abs() < 1e-15);
        assert!(tangential_coefficient(FRAC_PI_4).abs() < 1e-15);
        assert_eq!(tangential_coefficient(1.0), 0.0);
        assert_eq!(tangential_coefficient(-0.1), 0.0);
    }

    #[test]
    fn a_vertical_chord_makes_no_lift_only_drag() {
        let p = Params::default();
        let f = blade_forces(&p, 0.0, 0.0, 100.0, 1.0);
        assert!(f.lift.abs() < 1e-12 * f.drag);
        let expect = p.rho * p.s1 * p.wing_span.powi(4) * 3.4 * 1e4;
        assert!((f.drag - expect).abs() < 1e-12 * expect);
    }

    #[test]
    fn the_pitched_wing_lifts_on_both_half_strokes() {
        let p = Params::default();
        // In the forestroke (s = +1) the air swings the trailing edge back: psi < 0.
        let fore = blade_forces(&p, -0.6, 0.0, 100.0, 1.0);
        let back = blade_forces(&p, 0.6, 0.0, -100.0, -1.0);
        assert!(fore.lift > 0.0 && (fore.lift - back.lift).abs() < 1e-15);
        assert!(forward_force(fore.drag, 1.0, 0.3) < 0.0);
        assert!(outward_force(fore.drag, 1.0, 0.3) > 0.0);
    }

    #[test]
    fn the_rotational_force_follows_alpha_dot() {
        let p = Params::default();
        let still = blade_forces(&p, -0.3, 0.0, 100.0, 1.0);
        let rising = blade_forces(&p, -0.3, 50.0, 100.0, 1.0);
        let expect = p.c_rot * p.rho * p.s2 * p.wing_span.powi(4) * 50.0 * 100.0;
        assert!((rising.normal - still.normal - expect).abs() < 1e-12);
    }
}
