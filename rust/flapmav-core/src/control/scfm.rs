//! Controller 2 of the thesis, SCFM (split-cycle constant-period frequency modulation,
//! MODEL.md §6): the springs held at k_op and psi0 at 0, the lift through the stroke
//! frequency omega and the thrust through the split of the period between the half-strokes
//! (§2.1), each fed forward from the allocation and corrected by an LQR; steering sets the
//! splits of the two wings apart.

use super::allocation::{allocate, pitch_bias, steering_deviation, Body};
use super::config::FlightConfig;
use super::input::{ControlInput, Controller};
use crate::error::Error;
use crate::params::Params;
use crate::trim::trim;
use crate::vehicle::CycleCommand;

/// Controller 2 of the thesis: split-cycle constant-period frequency modulation.
#[derive(Clone, Debug)]
pub struct Scfm {
    gains: FlightConfig,
    body: Body,
    k_op: f64,
    omega: f64,
}

impl Scfm {
    /// SCFM for the vehicle `p`, its wings held at k_op.
    pub fn new(p: &Params, gains: &FlightConfig) -> Result<Self, Error> {
        Ok(Self::trimmed(p, gains, trim(p)?.k_op))
    }

    /// SCFM for the vehicle `p` whose k_op is known.
    pub fn trimmed(p: &Params, gains: &FlightConfig, k_op: f64) -> Self {
        Scfm { gains: gains.clone(), body: Body::of(p), k_op, omega: p.stroke_omega }
    }
}

impl Controller for Scfm {
    fn name(&self) -> &'static str {
        "scfm"
    }

    fn k_op(&self) -> f64 {
        self.k_op
    }

    fn command_from(&self, c: &ControlInput) -> CycleCommand {
        let (e, de) = c.errors();
        let (g, st) = (&self.gains.scfm, &self.gains.steer);
        let f = allocate(&self.body, &self.gains.pitch, c);
        let omega_ff = g.lift_ff * (f.lift_N - self.body.mass * self.body.g);
        let split_ff = g.thrust_ff * f.thrust_N;
        let omega = (self.omega + omega_ff - (g.lift[0] * e.z + g.lift[1] * de.z)).clamp(g.omega_min, g.omega_max);
        let split = 0.5 + split_ff - (g.thrust[0] * e.x + g.thrust[1] * de.x);
        // Steering: a positive deviation pushes the right wing forward (thrust falls with
        // the split, §5.4.1) and the left one back. Yawing comes first: the common split
        // gets what the limits leave.
        let yaw_max = st.yaw_share * 0.5 * (g.split_max - g.split_min);
        let yaw = (st.scfm_yaw * steering_deviation(st, c)).clamp(-yaw_max, yaw_max);
        let split = split.clamp(g.split_min + yaw.abs(), g.split_max - yaw.abs());
        let mut cmd =
            CycleCommand::symmetric(self.k_op, 0.0, omega, 0.5, pitch_bias(&self.gains.pitch, c, f.pitch_ref));
        cmd.split = [split - yaw, split + yaw];
        cmd
    }
}
