//! The ways a vehicle is commanded ([`Actuation`]): which of a cycle command's channels a
//! controller sets, or an agent's action holds, and which it leaves at hover.

use serde::{Deserialize, Serialize};

/// What a controller, or an agent through an environment, commands (the environments' action
/// layouts are in `env::spaces`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Actuation {
    /// Both wings' log10 k_rot and psi0, and beta_phi: the stroke stays nominal.
    Impedance,
    /// omega, both wings' delta, and beta_phi; k_rot = k_op and psi0 = 0. omega is shared
    /// by both wings so that they stay in phase (the vehicle steps whole common cycles).
    Scfm,
}

impl Actuation {
    /// Its name, as in configs: "impedance" or "scfm".
    pub fn name(self) -> &'static str {
        match self {
            Actuation::Impedance => "impedance",
            Actuation::Scfm => "scfm",
        }
    }
}
