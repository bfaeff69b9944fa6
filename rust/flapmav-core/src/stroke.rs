//! Stroke profiles (MODEL.md §2.1): the cosine with bias, and the split cycle.
//!
//! A [`Stroke`] holds the parameters of one whole cycle. They change only at cycle
//! boundaries, so the phase stays continuous. A cycle has two halves: the backstroke
//! from the front (+A0) to the back (phi_dot < 0, s = -1), lasting delta*T, then the
//! forestroke (phi_dot > 0, s = +1), lasting (1-delta)*T. Each half is a half cosine of
//! its own frequency; phi and phi_dot are continuous, phi_ddot jumps at the joints.
//! With delta = 0.5 the profile is the plain cosine phi = beta + A0 cos(omega t) of MIM.

use std::f64::consts::PI;

use crate::error::{check_field, Error, Range};
use crate::params::Params;

/// The stroke parameters of one cycle (§2.1).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stroke {
    /// Amplitude A0 (rad).
    pub amplitude: f64,
    /// Angular frequency omega = 2 pi / T (rad/s).
    pub omega: f64,
    /// Split delta: the backstroke's share of the period, in (0, 1).
    pub split: f64,
    /// Bias beta_phi (rad).
    pub bias: f64,
}

/// One half of a stroke cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Half {
    /// From the front to the back: phi_dot < 0, s = -1. First in each cycle.
    Back,
    /// From the back to the front: phi_dot > 0, s = +1.
    Fore,
}

impl Half {
    /// s = sign(phi_dot) during this half (§2.2).
    pub fn sign(self) -> f64 {
        match self {
            Half::Back => -1.0,
            Half::Fore => 1.0,
        }
    }
}

/// The stroke angle and its first two time derivatives at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrokeKinematics {
    /// phi (rad).
    pub phi: f64,
    /// phi_dot (rad/s).
    pub dphi: f64,
    /// phi_ddot (rad/s^2).
    pub ddphi: f64,
}

impl Stroke {
    /// The nominal stroke of the vehicle `p` (§1), with its bias.
    pub fn nominal(p: &Params) -> Self {
        Stroke { amplitude: p.stroke_amplitude, omega: p.stroke_omega, split: p.stroke_split, bias: p.stroke_bias }
    }

    /// The nominal stroke of `p` with some of its fields given: each `None` takes the
    /// nominal value.
    pub fn nominal_except(
        p: &Params,
        amplitude: Option<f64>,
        omega: Option<f64>,
        split: Option<f64>,
        bias: Option<f64>,
    ) -> Self {
        let n = Stroke::nominal(p);
        Stroke {
            amplitude: amplitude.unwrap_or(n.amplitude),
            omega: omega.unwrap_or(n.omega),
            split: split.unwrap_or(n.split),
            bias: bias.unwrap_or(n.bias),
        }
    }

    /// Checks the stroke against its physical ranges. Names the offending field.
    pub fn validate(&self) -> Result<(), Error> {
        check_field("amplitude", self.amplitude, Range::Open(0.0, PI / 2.0), "rad")?;
        check_field("omega", self.omega, Range::Positive, "rad/s")?;
        check_field("split", self.split, Range::Open(0.0, 1.0), "1")?;
        check_field("bias", self.bias, Range::Open(-PI / 2.0, PI / 2.0), "rad")
    }

    /// The period T = 2 pi / omega (s).
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega
    }

    /// How long `half` lasts (s): delta T for the backstroke, (1 - delta) T for the forestroke.
    pub fn half_duration(&self, half: Half) -> f64 {
        match half {
            Half::Back => self.split * self.period(),
            Half::Fore => (1.0 - self.split) * self.period(),
        }
    }

    /// The kinematics at time `tau` (s) after the start of `half`, with tau in
    /// [0, half_duration]. Taking the half explicitly keeps the sign s unambiguous at the
    /// reversals, where phi_dot = 0.
    pub fn kinematics(&self, half: Half, tau: f64) -> StrokeKinematics {
        self.kinematics_with(half, tau, f64::sin_cos)
    }

    /// [`Stroke::kinematics`] with the sine and cosine taken by `sin_cos` (the vehicle's
    /// lane kernel passes its own, vectorisable one).
    #[inline(always)]
    pub fn kinematics_with(&self, half: Half, tau: f64, sin_cos: impl Fn(f64) -> (f64, f64)) -> StrokeKinematics {
        self.half(half).kinematics_with(tau, sin_cos)
    }

    /// The constants of `half`, for evaluating its kinematics many times.
    #[inline(always)]
    pub fn half(&self, half: Half) -> HalfStroke {
        // Each half is a half cosine of frequency omega_h = pi / duration (§2.1):
        // omega/(2 delta) for the backstroke, omega/(2 (1 - delta)) for the forestroke.
        HalfStroke {
            amplitude: self.amplitude,
            bias: self.bias,
            omega_h: PI / self.half_duration(half),
            phase: match half {
                Half::Back => 0.0,
                Half::Fore => PI,
            },
        }
    }
}

/// One half of a stroke cycle, its constants worked out (§2.1): the kinematics at any
/// instant of it are then one sine-cosine pair and a few products.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfStroke {
    /// Amplitude A0 (rad).
    pub amplitude: f64,
    /// Bias beta_phi (rad).
    pub bias: f64,
    /// The half cosine's angular frequency omega_h = pi / duration (rad/s).
    pub omega_h: f64,
    /// Its phase at the start of the half: 0 for the backstroke, pi for the forestroke (rad).
    pub phase: f64,
}

impl HalfStroke {
    /// The kinematics at time `tau` (s) after the start of the half, the sine and cosine
    /// taken by `sin_cos`.
    #[inline(always)]
    pub fn kinematics_with(&self, tau: f64, sin_cos: impl Fn(f64) -> (f64, f64)) -> StrokeKinematics {
        let (sin, cos) = sin_cos(self.omega_h * tau + self.phase);
        StrokeKinematics {
            phi: self.bias + self.amplitude * cos,
            dphi: -self.amplitude * self.omega_h * sin,
            ddphi: -self.amplitude * self.omega_h * self.omega_h * cos,
        }
    }
}

/// How one stroke cycle is cut into RK4 substeps so that both reversals fall on
/// substep boundaries (§2.5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleGrid {
    /// Substeps in the backstroke.
    pub back_steps: u32,
    /// Substeps in the forestroke.
    pub fore_steps: u32,
    /// Step of the backstroke (s).
    pub back_h: f64,
    /// Step of the forestroke (s).
    pub fore_h: f64,
}

impl CycleGrid {
    /// Splits `substeps` between the halves in proportion to their durations, at least one
    /// each, so that the two step sizes are as close as a whole number allows.
    pub fn new(stroke: &Stroke, substeps: u32) -> Self {
        let back_steps = ((stroke.split * f64::from(substeps)).round() as u32).clamp(1, substeps - 1);
        let fore_steps = substeps - back_steps;
        CycleGrid {
            back_steps,
            fore_steps,
            back_h: stroke.half_duration(Half::Back) / f64::from(back_steps),
            fore_h: stroke.half_duration(Half::Fore) / f64::from(fore_steps),
        }
    }

    /// The halves in order, each with its step count and step size.
    pub fn halves(&self) -> [(Half, u32, f64); 2] {
        [(Half::Back, self.back_steps, self.back_h), (Half::Fore, self.fore_steps, self.fore_h)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stroke(split: f64) -> Stroke {
        Stroke { amplitude: PI / 3.0, omega: 50.0 * PI, split, bias: 0.1 }
    }

    #[test]
    fn half_split_is_the_plain_cosine() {
        let s = stroke(0.5);
        let t = 0.013;
        let k = s.kinematics(Half::Back, t);
        assert!((k.phi - (0.1 + PI / 3.0 * (s.omega * t).cos())).abs() < 1e-14);
        let t2 = 0.031;
        let k2 = s.kinematics(Half::Fore, t2 - s.period() / 2.0);
        assert!((k2.dphi + PI / 3.0 * s.omega * (s.omega * t2).sin()).abs() < 1e-9);
    }

    #[test]
    fn split_cycle_is_continuous_in_phi_and_phi_dot_at_the_joints() {
        let s = stroke(0.37);
        let end_back = s.kinematics(Half::Back, s.half_duration(Half::Back));
        let start_fore = s.kinematics(Half::Fore, 0.0);
        assert!((end_back.phi - start_fore.phi).abs() < 1e-12);
        assert!((end_back.phi - (0.1 - PI / 3.0)).abs() < 1e-12);
        assert!(end_back.dphi.abs() < 1e-9 && start_fore.dphi.abs() < 1e-12);
        let end_fore = s.kinematics(Half::Fore, s.half_duration(Half::Fore));
        assert!((end_fore.phi - (0.1 + PI / 3.0)).abs() < 1e-12);
        // phi_dot has the sign of the half inside it.
        assert!(s.kinematics(Half::Back, 0.004).dphi < 0.0);
        assert!(s.kinematics(Half::Fore, 0.004).dphi > 0.0);
    }

    #[test]
    fn grid_covers_the_period() {
        for split in [0.1, 0.37, 0.5, 0.6, 0.93] {
            let s = stroke(split);
            let g = CycleGrid::new(&s, 160);
            assert_eq!(g.back_steps + g.fore_steps, 160);
            let total = f64::from(g.back_steps) * g.back_h + f64::from(g.fore_steps) * g.fore_h;
            assert!((total - s.period()).abs() < 1e-15);
        }
    }

    #[test]
    fn bad_stroke_is_named() {
        let e = stroke(1.0).validate().unwrap_err().to_string();
        assert!(e.contains("split = 1.0"), "{e}");
    }
}
