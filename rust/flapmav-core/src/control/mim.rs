//! Controller 1 of the thesis, MIM (mechanical impedance manipulation, MODEL.md §6): the
//! stroke held, the lift through the springs' stiffness k_rot and the thrust through their
//! rest angle psi0, each fed forward from the allocation and corrected by an LQR; steering
//! and the optional roll loop set the two wings apart.

use super::allocation::{allocate, pitch_bias, steering_deviation, Body};
use super::config::FlightConfig;
use super::input::{ControlInput, Controller};
use crate::error::Error;
use crate::params::Params;
use crate::trim::trim;
use crate::vehicle::{CycleCommand, LEFT, RIGHT};

/// Controller 1 of the thesis: mechanical impedance manipulation (with the roll loop of the
/// [module docs](super) when `steer.mim_roll_dk` > 0).
#[derive(Clone, Debug)]
pub struct Mim {
    gains: FlightConfig,
    body: Body,
    k_op: f64,
    omega: f64,
    krot_range: (f64, f64),
    psi0_max: f64,
}

impl Mim {
    /// MIM for the vehicle `p`, trimmed at its own k_op.
    pub fn new(p: &Params, gains: &FlightConfig) -> Result<Self, Error> {
        Ok(Self::trimmed(p, gains, trim(p)?.k_op))
    }

    /// MIM for the vehicle `p` whose k_op is known.
    pub fn trimmed(p: &Params, gains: &FlightConfig, k_op: f64) -> Self {
        Mim {
            gains: gains.clone(),
            body: Body::of(p),
            k_op,
            omega: p.stroke_omega,
            krot_range: (p.krot_min, p.krot_max),
            psi0_max: p.psi0_max,
        }
    }
}

impl Controller for Mim {
    fn name(&self) -> &'static str {
        "mim"
    }

    fn k_op(&self) -> f64 {
        self.k_op
    }

    fn command_from(&self, c: &ControlInput) -> CycleCommand {
        let (e, de) = c.errors();
        let (g, st) = (&self.gains.mim, &self.gains.steer);
        let f = allocate(&self.body, &self.gains.pitch, c);
        let dk_ff = g.lift_ff * (f.lift_N - self.body.mass * self.body.g);
        let psi0_ff = g.thrust_ff * f.thrust_N;
        let dk = dk_ff - (g.lift[0] * e.z + g.lift[1] * de.z + g.lift[2] * (c.dk_filtered - dk_ff));
        let psi0 = psi0_ff - (g.thrust[0] * e.x + g.thrust[1] * de.x + g.thrust[2] * (c.psi0_filtered - psi0_ff));
        // The roll loop through the springs: the lower side softer, so that it lifts more
        // (lift falls with k_rot on the stiff side of its peak, §5.2); positive roll is the
        // right side down, which tilts the lift to the right (-lateral). Its reference
        // tilts the lift against the lateral error.
        let roll_ref = (st.mim_lateral[0] * e.y + st.mim_lateral[1] * de.y).clamp(-st.mim_roll_max, st.mim_roll_max);
        let roll_dk = st.mim_roll_dk * (c.roll - roll_ref);
        let krot = [dk - roll_dk, dk + roll_dk]
            .map(|d| (self.k_op * 10f64.powf(d)).clamp(self.krot_range.0, self.krot_range.1));
        // Steering: a positive deviation (reference to the left) pushes the right wing
        // forward (thrust falls with psi0, §5.3) and the left one back. Yawing comes first:
        // the common psi0 gets what the limit leaves.
        let yaw_max = st.yaw_share * self.psi0_max;
        let yaw = (st.mim_yaw * steering_deviation(st, c)).clamp(-yaw_max, yaw_max);
        let room = self.psi0_max - yaw.abs();
        let psi0 = psi0.clamp(-room, room);
        let mut psi0s = [psi0 - yaw, psi0 + yaw];
        // The roll correction, on the side the body has rolled to (positive roll: the right).
        let lower = if c.roll > 0.0 { RIGHT } else { LEFT };
        psi0s[lower] /= 1.0 + st.mim_roll * c.roll.abs();
        let mut cmd = CycleCommand::symmetric(0.0, 0.0, self.omega, 0.5, pitch_bias(&self.gains.pitch, c, f.pitch_ref));
        for ((imp, psi0), krot) in cmd.impedance.iter_mut().zip(psi0s).zip(krot) {
            (imp.krot, imp.psi0) = (krot, psi0);
        }
        cmd
    }
}
