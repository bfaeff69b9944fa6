//! The two hand-tuned baseline controllers of the thesis (MODEL.md §6), and their gains.
//!
//! Both keep the flight in the sagittal plane: the two wings get the same commands and
//! lateral thrust is not controlled. Both run once per stroke cycle, at its start, on the
//! state the vehicle has there (a stroboscopic sample, so the flapping's shaking of the body
//! within the cycle does not reach the feedback), and their output is held over the cycle.
//! They are stateless: what they need of the past (the filtered impedance and bias) is in
//! the vehicle's state, so a saved flight resumes exactly.
//!
//! - Pitch (both): a PD on body pitch drives the stroke bias beta_phi, limited, then
//!   low-passed at 10 Hz by the vehicle's bias filter.
//! - MIM: stroke fixed; LQR from the Z error to dK = log10(k_rot / k_op), and from the X
//!   error to psi0; outputs limited to the control range of §2.4, then low-passed at 10 Hz
//!   by the wings' impedance filters.
//! - SCFM: k_rot = k_op, psi0 = 0; lift from omega, thrust from the split delta, limited.
//!
//! The gains live in `config/flight.toml`; the LQR gains are written there by
//! `training/design_gains.py`.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::maneuver::Reference;
use crate::params::Params;
use crate::trim::trim;
use crate::vehicle::{CycleCommand, VehicleState};

/// The default gains and limits, as shipped in `config/flight.toml`.
pub const DEFAULT_FLIGHT_TOML: &str = include_str!("../config/flight.toml");

/// PD gains of the pitch loop (both controllers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PitchGains {
    /// Stroke bias per body pitch (rad/rad).
    pub kp: f64,
    /// Stroke bias per pitch rate (rad per rad/s).
    pub kd: f64,
    /// Limit of |beta_phi| (rad).
    pub bias_max: f64,
}

/// MIM gains: full-state LQR rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MimGains {
    /// dK = -(lift . [Z error (m), Zdot error (m/s), filtered dK]).
    pub lift: [f64; 3],
    /// psi0 = -(thrust . [X error (m), Xdot error (m/s), filtered psi0 (rad)]), rad.
    pub thrust: [f64; 3],
}

/// SCFM gains and limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScfmGains {
    /// omega = omega_nominal - (lift . [Z error (m), Zdot error (m/s)]), rad/s.
    pub lift: [f64; 2],
    /// split = 0.5 - (thrust . [X error (m), Xdot error (m/s)]).
    pub thrust: [f64; 2],
    /// Lower limit of omega (rad/s).
    pub omega_min: f64,
    /// Upper limit of omega (rad/s).
    pub omega_max: f64,
    /// Lower limit of the split.
    pub split_min: f64,
    /// Upper limit of the split.
    pub split_max: f64,
}

/// Where a flight loses control.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightLimits {
    /// Lower corner of the flight box, world axes (m).
    pub box_min: [f64; 3],
    /// Upper corner of the flight box, world axes (m).
    pub box_max: [f64; 3],
    /// Largest angle between body z and world Z before the vehicle counts as tumbled (rad).
    pub max_tilt: f64,
}

/// Everything of a flight that is not the model: gains and limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightConfig {
    /// Pitch loop, both controllers.
    pub pitch: PitchGains,
    /// MIM lift and thrust.
    pub mim: MimGains,
    /// SCFM lift and thrust.
    pub scfm: ScfmGains,
    /// Lost-control limits.
    pub limits: FlightLimits,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self::from_toml_str(DEFAULT_FLIGHT_TOML).expect("the shipped config/flight.toml is valid")
    }
}

impl FlightConfig {
    /// Parses and checks a complete flight config.
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        let c: FlightConfig = toml::from_str(text).map_err(|e| Error::Config(e.message().to_owned()))?;
        c.validate()?;
        Ok(c)
    }

    /// Parses and checks a complete flight config given as JSON.
    pub fn from_json_str(text: &str) -> Result<Self, Error> {
        let c: FlightConfig = serde_json::from_str(text).map_err(|e| Error::Config(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Loads a flight config (TOML) from a file.
    pub fn from_path(path: &std::path::Path) -> Result<Self, Error> {
        let text =
            std::fs::read_to_string(path).map_err(|e| Error::Config(format!("cannot read {}: {e}", path.display())))?;
        Self::from_toml_str(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))
    }

    /// This config with whole sections replaced: `sections` maps a section's name (`pitch`,
    /// `mim`, `scfm`, `limits`) to a JSON object of all its fields. The result is checked.
    pub fn with_sections(
        &self,
        sections: impl IntoIterator<Item = (String, serde_json::Value)>,
    ) -> Result<Self, Error> {
        let mut map = match serde_json::to_value(self) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => unreachable!("a flight config serialises to an object"),
        };
        map.extend(sections);
        let c: FlightConfig =
            serde_json::from_value(serde_json::Value::Object(map)).map_err(|e| Error::Config(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks that every number is finite and every limit pair is ordered.
    pub fn validate(&self) -> Result<(), Error> {
        let s = &self.scfm;
        let l = &self.limits;
        let all: Vec<f64> = [self.pitch.kp, self.pitch.kd, self.pitch.bias_max, l.max_tilt]
            .into_iter()
            .chain(self.mim.lift)
            .chain(self.mim.thrust)
            .chain(s.lift)
            .chain(s.thrust)
            .chain([s.omega_min, s.omega_max, s.split_min, s.split_max])
            .chain(l.box_min)
            .chain(l.box_max)
            .collect();
        if !all.iter().all(|x| x.is_finite()) {
            return Err(Error::Invalid("every gain and limit of the flight config must be finite".into()));
        }
        let ordered = [
            ("scfm.omega_min < scfm.omega_max", 0.0 < s.omega_min && s.omega_min < s.omega_max),
            (
                "0 < scfm.split_min < scfm.split_max < 1",
                0.0 < s.split_min && s.split_min < s.split_max && s.split_max < 1.0,
            ),
            (
                "0 < pitch.bias_max < pi/2",
                0.0 < self.pitch.bias_max && self.pitch.bias_max < std::f64::consts::FRAC_PI_2,
            ),
            ("limits.box_min < limits.box_max", (0..3).all(|i| l.box_min[i] < l.box_max[i])),
            ("0 < limits.max_tilt <= pi", 0.0 < l.max_tilt && l.max_tilt <= std::f64::consts::PI),
        ];
        for (rule, ok) in ordered {
            if !ok {
                return Err(Error::Invalid(format!("flight config: {rule} does not hold")));
            }
        }
        Ok(())
    }
}

/// What a baseline controller looks at: errors against the reference (world axes), body
/// pitch and its rate, and the filtered impedance. Built from a vehicle's state, or from an
/// environment's observation, so that the same controller flies both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlInput {
    /// Position minus reference position (m).
    pub error: Vector3<f64>,
    /// Mean velocity over the last cycle minus reference velocity (m/s).
    pub error_rate: Vector3<f64>,
    /// Body pitch (rad), positive nose down.
    pub pitch: f64,
    /// Mean pitch rate over the last cycle (rad/s).
    pub pitch_rate: f64,
    /// Mean over the wings of log10(k_rot / k_op), filtered.
    pub dk_filtered: f64,
    /// Mean over the wings of psi0 (rad), filtered.
    pub psi0_filtered: f64,
}

impl ControlInput {
    /// The input of a controller trimmed at `k_op`, for `state` tracking `r`.
    pub fn new(state: &VehicleState, r: &Reference, k_op: f64) -> Self {
        let n = state.wings.len() as f64;
        ControlInput {
            error: state.position - r.position,
            error_rate: state.mean_velocity - r.velocity,
            pitch: state.roll_pitch_yaw()[1],
            pitch_rate: state.mean_rates.y,
            dk_filtered: state.wings.iter().map(|w| w.log10_krot).sum::<f64>() / n - k_op.log10(),
            psi0_filtered: state.wings.iter().map(|w| w.psi0).sum::<f64>() / n,
        }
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

/// The pitch PD (§6): beta = kp * pitch + kd * pitch_rate, limited; the rate is the mean
/// over the last cycle. Positive pitch is nose down (§3.1), and a forward bias moves the
/// centre of pressure ahead of the centre of mass, where lift turns the nose up: so the
/// signs are positive.
fn pitch_bias(g: &PitchGains, input: &ControlInput) -> f64 {
    (g.kp * input.pitch + g.kd * input.pitch_rate).clamp(-g.bias_max, g.bias_max)
}

/// Controller 1 of the thesis: mechanical impedance manipulation.
#[derive(Clone, Debug)]
pub struct Mim {
    gains: FlightConfig,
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
        let (e, de) = (c.error, c.error_rate);
        let g = &self.gains.mim;
        let dk = -(g.lift[0] * e.z + g.lift[1] * de.z + g.lift[2] * c.dk_filtered);
        let psi0 = -(g.thrust[0] * e.x + g.thrust[1] * de.x + g.thrust[2] * c.psi0_filtered);
        let krot = (self.k_op * 10f64.powf(dk)).clamp(self.krot_range.0, self.krot_range.1);
        let psi0 = psi0.clamp(-self.psi0_max, self.psi0_max);
        CycleCommand::symmetric(krot, psi0, self.omega, 0.5, pitch_bias(&self.gains.pitch, c))
    }
}

/// Controller 2 of the thesis: split-cycle constant-period frequency modulation.
#[derive(Clone, Debug)]
pub struct Scfm {
    gains: FlightConfig,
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
        Scfm { gains: gains.clone(), k_op, omega: p.stroke_omega }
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
        let (e, de) = (c.error, c.error_rate);
        let g = &self.gains.scfm;
        let omega = (self.omega - (g.lift[0] * e.z + g.lift[1] * de.z)).clamp(g.omega_min, g.omega_max);
        let split = (0.5 - (g.thrust[0] * e.x + g.thrust[1] * de.x)).clamp(g.split_min, g.split_max);
        CycleCommand::symmetric(self.k_op, 0.0, omega, split, pitch_bias(&self.gains.pitch, c))
    }
}

/// The names of the baseline controllers.
pub const BASELINES: [&str; 2] = ["mim", "scfm"];

/// A baseline controller by name: "mim" or "scfm".
pub fn baseline(name: &str, p: &Params, gains: &FlightConfig) -> Result<Box<dyn Controller>, Error> {
    baseline_trimmed(name, p, gains, trim(p)?.k_op)
}

/// [`baseline`] for a vehicle whose k_op is known already.
pub fn baseline_trimmed(name: &str, p: &Params, gains: &FlightConfig, k_op: f64) -> Result<Box<dyn Controller>, Error> {
    match name {
        "mim" => Ok(Box::new(Mim::trimmed(p, gains, k_op))),
        "scfm" => Ok(Box::new(Scfm::trimmed(p, gains, k_op))),
        other => Err(Error::Invalid(format!(
            "controller {other:?} is not one of {}",
            BASELINES.map(|b| format!("{b:?}")).join(", ")
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_config_parses_and_bad_ones_are_refused() {
        let c = FlightConfig::default();
        assert_eq!(c.scfm.split_min, 0.4);
        let bad = DEFAULT_FLIGHT_TOML.replace("split_min = 0.4", "split_min = 0.7");
        assert!(FlightConfig::from_toml_str(&bad).unwrap_err().to_string().contains("split_min"));
        let unknown = format!("{DEFAULT_FLIGHT_TOML}\n[extra]\nx = 1\n");
        assert!(FlightConfig::from_toml_str(&unknown).is_err());
    }

    #[test]
    fn outputs_are_limited() {
        let p = Params::default();
        let c = FlightConfig::default();
        let mut s = VehicleState::hovering(&p, trim(&p).unwrap().k_op).unwrap();
        s.position = nalgebra::Vector3::new(-50.0, 0.0, -50.0); // far behind and below
        let r = crate::maneuver::Maneuver::builtin("hover").unwrap().reference(0.0);
        let m = Mim::new(&p, &c).unwrap().command(&s, &r);
        assert!(m.impedance[0].krot >= p.krot_min && m.impedance[0].psi0.abs() <= p.psi0_max + 1e-15);
        assert!(m.impedance[0].psi0 < 0.0, "behind the reference: push forward");
        let sc = Scfm::new(&p, &c).unwrap().command(&s, &r);
        assert_eq!((sc.omega, sc.split[0]), (c.scfm.omega_max, c.scfm.split_min));
    }
}
