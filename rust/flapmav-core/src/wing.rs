//! One wing's passive pitch on its tunable torsional spring, with the impedance filter
//! (MODEL.md §2.4).
//!
//! J_psi psi_ddot + b_psi psi_dot + k_rot (psi - psi0) = -s z_CoP F_N.
//!
//! The joint does not take a commanded stiffness and equilibrium at once: a first-order
//! low-pass of cut-off `impedance_filter_hz` acts on log10(k_rot) and on psi0. The filter's
//! output is part of the state; its rates give k_rot_dot and psi0_dot for the energy model.

use std::f64::consts::{LN_10, PI};

use crate::aero::PlaneForce;
use crate::energy;
use crate::params::Params;
use crate::stroke::StrokeKinematics;

/// The state of one wing joint.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WingState {
    /// Pitch angle psi (rad), from the vertical (§2.2).
    pub psi: f64,
    /// Pitch rate psi_dot (rad/s).
    pub dpsi: f64,
    /// Filtered log10 of the joint stiffness, log10(k_rot / (N*m/rad)).
    pub log10_krot: f64,
    /// Filtered spring equilibrium psi0 (rad).
    pub psi0: f64,
}

/// An impedance command: the input of the filter (§2.4).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ImpedanceCommand {
    /// Commanded stiffness k_rot (N*m/rad).
    pub krot: f64,
    /// Commanded equilibrium psi0 (rad).
    pub psi0: f64,
}

impl ImpedanceCommand {
    /// Stiffness `krot` about the equilibrium `psi0`; none: the neutral psi0 = 0, the wing
    /// hanging vertically (§2.2).
    pub fn new(krot: f64, psi0: Option<f64>) -> Self {
        ImpedanceCommand { krot, psi0: psi0.unwrap_or(0.0) }
    }
}

/// What the impedance filter drives toward: the command in the filter's coordinates.
/// Computed once per command, not at every evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterTarget {
    /// log10 of the commanded k_rot.
    pub log10_krot: f64,
    /// Commanded psi0 (rad).
    pub psi0: f64,
}

impl From<&ImpedanceCommand> for FilterTarget {
    fn from(c: &ImpedanceCommand) -> Self {
        FilterTarget { log10_krot: c.krot.log10(), psi0: c.psi0 }
    }
}

impl WingState {
    /// A wing at rest at the spring's equilibrium, with the filter settled on `cmd`.
    pub fn settled(cmd: &ImpedanceCommand) -> Self {
        WingState { psi: cmd.psi0, dpsi: 0.0, log10_krot: cmd.krot.log10(), psi0: cmd.psi0 }
    }

    /// The joint's current stiffness k_rot = 10^log10_krot (N*m/rad).
    pub fn krot(&self) -> f64 {
        (self.log10_krot * LN_10).exp()
    }

    /// The stiffness the joint exerts (N*m/rad, §2.4): k_rot_gain times [`WingState::krot`],
    /// the commanded one.
    pub fn stiffness(&self, p: &Params) -> f64 {
        p.k_rot_gain * self.krot()
    }
}

/// The time derivative of a wing's state, with the powers it costs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WingRates {
    /// d/dt of each field of [`WingState`].
    pub d: WingState,
    /// tau_phi phi_dot (W), §4, signed: the stroke power is its magnitude, which the
    /// integrators take with [`crate::energy::abs_simpson`].
    pub stroke_power_signed: f64,
    /// Impedance-actuator power |P_IM| (W), §4.
    pub impedance_power: f64,
    /// The signed powers of the active-pitch readings (W), §4: the first is E_psi's,
    /// tau_psi psi_dot of an actuator in the spring's place ([`energy::pitch_powers`]).
    pub pitch_powers: [f64; energy::PITCH_CHANNELS],
}

/// The rates of one wing under the aerodynamic force `force` (hover or relative airflow,
/// see [`crate::aero`]), given its stroke kinematics.
pub fn wing_rates(
    p: &Params,
    kin: &StrokeKinematics,
    w: &WingState,
    target: &FilterTarget,
    force: &PlaneForce,
) -> WingRates {
    let krot = w.stiffness(p);
    let deflection = w.psi - w.psi0;
    // §2.4: J_psi psi_ddot = -b_psi psi_dot - k_rot (psi - psi0) - s z_CoP F_N.
    let ddpsi = (-p.b_psi * w.dpsi - krot * deflection - force.s * p.z_cop() * force.normal) / p.j_psi;
    // §2.4: first-order low-pass on log10(k_rot) and psi0.
    let omega_c = 2.0 * PI * p.impedance_filter_hz;
    let d_log10_krot = omega_c * (target.log10_krot - w.log10_krot);
    let dpsi0 = omega_c * (target.psi0 - w.psi0);
    let dkrot = krot * LN_10 * d_log10_krot;
    WingRates {
        d: WingState { psi: w.dpsi, dpsi: ddpsi, log10_krot: d_log10_krot, psi0: dpsi0 },
        stroke_power_signed: energy::signed_stroke_power(p, force.along_t, kin.dphi, kin.ddphi),
        impedance_power: energy::impedance_power(p, krot, dkrot, deflection, dpsi0),
        pitch_powers: energy::pitch_powers(p, krot, deflection, w.dpsi, ddpsi),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aero;

    #[test]
    fn a_settled_wing_at_rest_stays_put_without_airflow() {
        let p = Params::default();
        let cmd = ImpedanceCommand { krot: 5e-3, psi0: 0.2 };
        let w = WingState::settled(&cmd);
        let still = StrokeKinematics { phi: 0.0, dphi: 0.0, ddphi: 0.0 };
        let r = wing_rates(&p, &still, &w, &(&cmd).into(), &aero::hover_force(&p, w.psi, w.dpsi, still.dphi, 1.0));
        assert_eq!(r.d, WingState::default());
        assert_eq!(r.impedance_power, 0.0);
    }

    #[test]
    fn the_filter_moves_toward_the_command_at_its_cut_off() {
        let p = Params::default();
        let w = WingState::settled(&ImpedanceCommand { krot: 1e-3, psi0: 0.0 });
        let cmd = ImpedanceCommand { krot: 1e-2, psi0: 0.1 };
        let still = StrokeKinematics { phi: 0.0, dphi: 0.0, ddphi: 0.0 };
        let r = wing_rates(&p, &still, &w, &(&cmd).into(), &aero::hover_force(&p, w.psi, w.dpsi, still.dphi, 1.0));
        let omega_c = 2.0 * PI * 10.0;
        assert!((r.d.log10_krot - omega_c).abs() < 1e-12);
        assert!((r.d.psi0 - 0.1 * omega_c).abs() < 1e-12);
        assert!(r.impedance_power > 0.0);
    }

    #[test]
    fn air_load_pitches_the_trailing_edge_back() {
        let p = Params::default();
        let cmd = ImpedanceCommand { krot: 5e-3, psi0: 0.0 };
        let w = WingState::settled(&cmd);
        let fore = StrokeKinematics { phi: 0.0, dphi: 150.0, ddphi: 0.0 };
        assert!(
            wing_rates(&p, &fore, &w, &(&cmd).into(), &aero::hover_force(&p, w.psi, w.dpsi, fore.dphi, 1.0)).d.dpsi
                < 0.0
        );
    }
}
