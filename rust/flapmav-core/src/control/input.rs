//! What a baseline controller sees and what it gives: [`ControlInput`] (the errors against
//! the reference, the reference's motion, the body's heading, roll and pitch, the filtered
//! impedance), built from a vehicle's state or from an environment's observation; the
//! attitude angles it feeds back ([`heading_pitch_roll`]); and the [`Controller`] trait, one
//! command per stroke cycle.

use nalgebra::Vector3;

use crate::maneuver::Reference;
use crate::vehicle::{CycleCommand, VehicleState};

/// What a baseline controller looks at: errors against the reference, the reference's
/// velocity and acceleration (world axes), the body's heading, roll and pitch, and the
/// filtered impedance. Built from a vehicle's state, or from an environment's observation,
/// so that the same controller flies both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlInput {
    /// Position minus reference position, world axes (m).
    pub error: Vector3<f64>,
    /// Mean velocity over the last cycle minus reference velocity, world axes (m/s).
    pub error_rate: Vector3<f64>,
    /// The reference's velocity, world axes (m/s).
    pub ref_velocity: Vector3<f64>,
    /// The reference's acceleration, world axes (m/s^2).
    pub ref_acceleration: Vector3<f64>,
    /// Heading: the angle of the body's x axis projected on the horizontal, from world X
    /// toward world Y (rad).
    pub heading: f64,
    /// Roll about the body's x axis, positive when the right side is down (rad).
    pub roll: f64,
    /// Body pitch: the nose's angle below the horizontal (rad), positive nose down.
    pub pitch: f64,
    /// Mean pitch rate over the last cycle (rad/s).
    pub pitch_rate: f64,
    /// Mean over the wings of log10(k_rot / k_op), filtered.
    pub dk_filtered: f64,
    /// Mean over the wings of psi0 (rad), filtered.
    pub psi0_filtered: f64,
}

/// Heading, pitch and roll (see [`ControlInput`]): the Z-Y'-X'' angles of the attitude, from
/// the body's x and y axes in world axes (the first two columns of the body-to-world
/// rotation). These, not the X-Y'-Z'' angles of the logs (§3.1), are what the controllers
/// feed back: once the body has yawed, an X-Y'-Z'' "pitch" is a tilt toward world X, which
/// need no longer be where the nose points. With no yaw and no roll the two pitches agree.
pub fn heading_pitch_roll(body_x: &Vector3<f64>, body_y: &Vector3<f64>) -> [f64; 3] {
    let body_z = body_x.cross(body_y);
    [body_x.y.atan2(body_x.x), (-body_x.z).clamp(-1.0, 1.0).asin(), body_y.z.atan2(body_z.z)]
}

impl ControlInput {
    /// The input of a controller trimmed at `k_op`, for `state` tracking `r`.
    pub fn new(state: &VehicleState, r: &Reference, k_op: f64) -> Self {
        let n = state.wings.len() as f64;
        let rot = state.attitude.to_rotation_matrix();
        let [heading, pitch, roll] = heading_pitch_roll(&rot.matrix().column(0).into(), &rot.matrix().column(1).into());
        ControlInput {
            error: state.position - r.position,
            error_rate: state.mean_velocity - r.velocity,
            ref_velocity: r.velocity,
            ref_acceleration: r.acceleration,
            heading,
            roll,
            pitch,
            pitch_rate: state.mean_rates.y,
            dk_filtered: state.wings.iter().map(|w| w.log10_krot).sum::<f64>() / n - k_op.log10(),
            psi0_filtered: state.wings.iter().map(|w| w.psi0).sum::<f64>() / n,
        }
    }

    /// A world vector in the heading frame: (forward, lateral, up).
    pub(super) fn along_heading(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let (sin, cos) = self.heading.sin_cos();
        Vector3::new(cos * v.x + sin * v.y, -sin * v.x + cos * v.y, v.z)
    }

    /// The error and its rate in the heading frame.
    pub(super) fn errors(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.along_heading(&self.error), self.along_heading(&self.error_rate))
    }
}

/// A baseline controller: one command per stroke cycle from the state at its start.
pub trait Controller: Send + Sync {
    /// Its name in tables ("mim", "scfm").
    fn name(&self) -> &'static str;
    /// The hover stiffness it is trimmed at (N*m/rad).
    fn k_op(&self) -> f64;
    /// The command for a cycle, from what the controller sees.
    fn command_from(&self, input: &ControlInput) -> CycleCommand;
    /// The command for the cycle that starts at `state`, tracking `reference`.
    fn command(&self, state: &VehicleState, reference: &Reference) -> CycleCommand {
        self.command_from(&ControlInput::new(state, reference, self.k_op()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_pitch_and_roll_read_back_an_attitude() {
        let (h, pt, r) = (0.7, 0.2, -0.1);
        // Z-Y'-X'': yaw about world Z, then pitch about the new y (nose down), then roll.
        let q = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), h)
            * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pt)
            * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r);
        let m = q.to_rotation_matrix();
        let got = heading_pitch_roll(&m.matrix().column(0).into(), &m.matrix().column(1).into());
        for (a, b) in got.iter().zip([h, pt, r]) {
            assert!((a - b).abs() < 1e-12, "{got:?}");
        }
    }
}
