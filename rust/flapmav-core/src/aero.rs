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

/// [`tangential_coefficient`] from cos(alpha), alpha in [0, pi]: alpha <= pi/4 is
/// cos(alpha) >= cos(pi/4), and cos(2 alpha) = 2 cos^2(alpha) - 1.
pub fn tangential_coefficient_of_cos(cos_a: f64) -> f64 {
    if cos_a >= std::f64::consts::FRAC_1_SQRT_2 {
        let c2 = 2.0 * cos_a * cos_a - 1.0;
        0.4 * c2 * c2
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
    let (sin_psi, cos_psi) = psi.sin_cos();
    blade_forces_trig(p, psi, sin_psi, cos_psi, dpsi, dphi, s)
}

/// [`blade_forces`] given sin(psi) and cos(psi) already: with alpha = pi/2 + s psi,
/// sin(alpha) = cos(psi) and cos(alpha) = -s sin(psi), so no further trigonometry is needed.
pub fn blade_forces_trig(
    p: &Params,
    psi: f64,
    sin_psi: f64,
    cos_psi: f64,
    dpsi: f64,
    dphi: f64,
    s: f64,
) -> BladeForces {
    let (sin_a, cos_a) = (cos_psi, -s * sin_psi);
    // F_N,rot = c_rot rho S2 R^4 alpha_dot |phi_dot|, with alpha_dot = s psi_dot.
    let (normal, lift, drag) = normal_lift_drag(p, sin_a, cos_a, dphi * dphi, s * dpsi * dphi.abs());
    BladeForces { alpha: angle_of_attack(psi, s), normal, lift, drag }
}

/// F_N, F_Z and F_D (§2.3) from the angle of attack (as its sine and cosine), the squared
/// flapping rate (rad^2/s^2) and alpha_dot |phi_dot| (rad^2/s^2).
fn normal_lift_drag(p: &Params, sin_a: f64, cos_a: f64, rate2: f64, rot: f64) -> (f64, f64, f64) {
    let r4 = p.wing_span * p.wing_span * p.wing_span * p.wing_span;
    let q = p.rho * p.s1 * r4 * rate2;
    let normal = q * 3.4 * sin_a + p.c_rot * p.rho * p.s2 * r4 * rot;
    let tangential = q * tangential_coefficient_of_cos(cos_a);
    (normal, normal * cos_a - tangential * sin_a, normal * sin_a + tangential * cos_a)
}

/// The force of one wing in its stroke plane, in the wing's own (right-wing) axes: the
/// components along e_t (the stroke direction at phi, §3.2) and along body z. The spanwise
/// component is zero in this model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlaneForce {
    /// Component along e_t = (cos phi, sin phi, 0) (N).
    pub along_t: f64,
    /// Component along body z (N): the lift.
    pub along_z: f64,
    /// Total normal force F_N (N), which loads the pitch joint (§2.4).
    pub normal: f64,
    /// s: the sign of the wing's stroke-wise motion through the air (§2.2).
    pub s: f64,
}

impl PlaneForce {
    /// Forward force F_X (N), along body x (§2.3: -s F_D cos phi in hover).
    pub fn forward(&self, phi: f64) -> f64 {
        self.along_t * phi.cos()
    }

    /// Outward force F_Y (N), away from the body's mid-plane (§2.3: s F_D sin phi in hover).
    pub fn outward(&self, phi: f64) -> f64 {
        -self.along_t * phi.sin()
    }
}

/// Hover airflow (§2.3, §3.4): F = F_Z e_z - s F_D e_t.
pub fn hover_force(p: &Params, psi: f64, dpsi: f64, dphi: f64, s: f64) -> PlaneForce {
    let (sin_psi, cos_psi) = psi.sin_cos();
    hover_force_trig(p, psi, sin_psi, cos_psi, dpsi, dphi, s)
}

/// [`hover_force`] given sin(psi) and cos(psi) already.
pub fn hover_force_trig(p: &Params, psi: f64, sin_psi: f64, cos_psi: f64, dpsi: f64, dphi: f64, s: f64) -> PlaneForce {
    let f = blade_forces_trig(p, psi, sin_psi, cos_psi, dpsi, dphi, s);
    PlaneForce { along_t: -s * f.drag, along_z: f.lift, normal: f.normal, s }
}

/// Relative airflow (§3.4): the wing's velocity through the air at the centre of pressure
/// is (u_t, u_z) in the (e_t, e_z) plane, flapping and body motion together. The one blade
/// element at the CoP stands for the wing: the flapping rate is replaced by the equivalent
/// rate |u| / r_CoP, the angle of attack is that between the motion and the chord, drag
/// opposes the motion and lift is normal to it. With u_z = 0 and u_t = phi_dot r_CoP this is
/// [`hover_force`] to rounding. `s_stroke` is used for s when u_t = 0.
///
/// Why one element and not a blade-element integral: MODEL.md §1 gives the wing only as the
/// lumped shape coefficients S1, S2 (the second moments of the chord, with the factor 1/2)
/// and the CoP, not its chord distribution c(r), which an integral over the span would need.
/// What the CoP element misses is known in form: per element the dynamic pressure is
/// (phi_dot r + v)^2, whose cross and v^2 terms weigh the chord's first and zeroth moments,
/// while the CoP element weighs them by S2 / r_CoP and S2 / r_CoP^2. For a rectangular
/// planform (an assumption, for scale only) that is 8 % low on the cross term and 36 % low on
/// the v^2 term, so the relative airflow is a first-order account of the body's motion, good
/// while v stays well below the flapping speed at the CoP (about 9.5 m/s at the nominal
/// stroke), and a rough one at forward-flight speeds.
pub fn relative_force(p: &Params, psi: f64, dpsi: f64, u_t: f64, u_z: f64, s_stroke: f64) -> PlaneForce {
    let (sin_psi, cos_psi) = psi.sin_cos();
    relative_force_trig(p, sin_psi, cos_psi, dpsi, u_t, u_z, s_stroke)
}

/// [`relative_force`] given sin(psi) and cos(psi) already.
pub fn relative_force_trig(
    p: &Params,
    sin_psi: f64,
    cos_psi: f64,
    dpsi: f64,
    u_t: f64,
    u_z: f64,
    s_stroke: f64,
) -> PlaneForce {
    let speed = u_t.hypot(u_z);
    let s = if u_t == 0.0 { s_stroke } else { u_t.signum() };
    if speed == 0.0 {
        return PlaneForce { s, ..PlaneForce::default() };
    }
    let (d_t, d_z) = (u_t / speed, u_z / speed);
    // alpha is the angle between the motion and the chord from trailing to leading edge,
    // -e_chord = (-sin psi, cos psi); with d = (s, 0) it is pi/2 + s psi (§2.2). alpha is
    // in [0, pi], so sin(alpha) >= 0.
    let cos_a = (-d_t * sin_psi + d_z * cos_psi).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).sqrt();
    let rate = speed / p.r_cop();
    let (normal, lift, drag) = normal_lift_drag(p, sin_a, cos_a, rate * rate, s * dpsi * rate);
    // Drag along -d; lift along l = s (-d_z, d_t), which is +e_z for d = (s, 0).
    PlaneForce { along_t: -drag * d_t - lift * s * d_z, along_z: -drag * d_z + lift * s * d_t, normal, s }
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
        for i in 0..=400 {
            let alpha = std::f64::consts::PI * f64::from(i) / 400.0;
            let (a, b) = (tangential_coefficient(alpha), tangential_coefficient_of_cos(alpha.cos()));
            assert!((a - b).abs() < 1e-12, "{alpha}: {a} {b}");
        }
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
        let plane = hover_force(&p, -0.6, 0.0, 100.0, 1.0);
        assert!(plane.forward(0.3) < 0.0 && plane.outward(0.3) > 0.0);
    }

    #[test]
    fn relative_airflow_at_rest_is_hover_airflow() {
        let p = Params::default();
        for (psi, dpsi, dphi, s) in [(-0.5, 30.0, 120.0, 1.0), (0.4, -80.0, -90.0, -1.0), (0.0, 0.0, 50.0, 1.0)] {
            let h = hover_force(&p, psi, dpsi, dphi, s);
            let r = relative_force(&p, psi, dpsi, dphi * p.r_cop(), 0.0, s);
            for (a, b) in [(h.along_t, r.along_t), (h.along_z, r.along_z), (h.normal, r.normal)] {
                assert!((a - b).abs() <= 1e-12 * h.normal.abs().max(1e-9), "{h:?} {r:?}");
            }
        }
    }

    #[test]
    fn a_rising_wing_sees_less_angle_and_loses_lift() {
        let p = Params::default();
        let still = relative_force(&p, -0.5, 0.0, 8.0, 0.0, 1.0);
        let rising = relative_force(&p, -0.5, 0.0, 8.0, 1.0, 1.0);
        assert!(rising.along_z < still.along_z);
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
