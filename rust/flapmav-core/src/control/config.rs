//! The flight config ([`FlightConfig`]): everything of a flight that is not the model, the
//! baselines' gains (pitch, steering, MIM, SCFM; MODEL.md §6) and the limits where a flight
//! loses control, as shipped in `config/flight.toml`; its parsing, section overrides and
//! checks. What each gain does is told in the [`control`](super) module docs.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{check_field, Error, Range};
use crate::fields::{json_error, merge_toml, toml_error, value_error};

/// The default gains and limits, as shipped in `config/flight.toml`.
pub const DEFAULT_FLIGHT_TOML: &str = include_str!("../../config/flight.toml");

/// The pitch loop and its reference (both controllers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PitchGains {
    /// Stroke bias per pitch error (rad/rad).
    pub kp: f64,
    /// Stroke bias per pitch rate (rad per rad/s).
    pub kd: f64,
    /// Limit of |beta_phi| (rad).
    pub bias_max: f64,
    /// Limit of |pitch_ref| (rad).
    pub ref_max: f64,
    /// The share of the forward force asked for that the thrust channel supplies; the body
    /// tilt supplies the rest (1).
    pub thrust_share: f64,
}

/// The steering mode (thesis §6.2.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteerGains {
    /// Steering acts when the bearing of the reference deviates from the heading line by
    /// more than this (rad).
    pub deadband: f64,
    /// ... and the reference is at least this far away, horizontally (m).
    pub min_distance_m: f64,
    /// The largest share of a thrust command's range (psi0, or the split) that yawing may
    /// take; the common command keeps the rest (1).
    pub yaw_share: f64,
    /// MIM: the psi0 of the two wings is set apart by +-(mim_yaw * deviation) (rad/rad).
    pub mim_yaw: f64,
    /// MIM: |psi0| on the side the body has rolled to is divided by 1 + mim_roll * |roll|
    /// (1/rad; the thesis's eta).
    pub mim_roll: f64,
    /// MIM: and dK of the two wings is set apart by +-(mim_roll_dk * (roll - roll_ref)),
    /// the lower side softer (more lift): not in the thesis (see [`Mim`](super::Mim)) (1/rad).
    pub mim_roll_dk: f64,
    /// MIM: the roll reference from the lateral error, roll_ref = mim_lateral . [lateral
    /// error (m), its rate (m/s)] (rad per m, rad per m/s): not in the thesis.
    pub mim_lateral: [f64; 2],
    /// MIM: the limit of |roll_ref| (rad).
    pub mim_roll_max: f64,
    /// SCFM: the split of the two wings is set apart by +-(scfm_yaw * deviation) (1/rad).
    pub scfm_yaw: f64,
}

/// MIM gains: full-state LQR rows and feed-forward slopes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MimGains {
    /// dK = dK_ff - (lift . [Z error (m), Zdot error (m/s), filtered dK - dK_ff]).
    pub lift: [f64; 3],
    /// psi0 = psi0_ff - (thrust . [forward error (m), its rate (m/s), filtered psi0 - psi0_ff]), rad.
    pub thrust: [f64; 3],
    /// dK_ff = lift_ff * (lift asked for - body weight): dK per N.
    pub lift_ff: f64,
    /// psi0_ff = thrust_ff * thrust asked for: rad per N.
    pub thrust_ff: f64,
}

/// SCFM gains and limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScfmGains {
    /// omega = omega_nominal + omega_ff - (lift . [Z error (m), Zdot error (m/s)]), rad/s.
    pub lift: [f64; 2],
    /// split = 0.5 + split_ff - (thrust . [forward error (m), its rate (m/s)]).
    pub thrust: [f64; 2],
    /// omega_ff = lift_ff * (lift asked for - body weight): rad/s per N.
    pub lift_ff: f64,
    /// split_ff = thrust_ff * thrust asked for: per N.
    pub thrust_ff: f64,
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
    /// Half-widths of the flight box, which moves with the reference position: a flight
    /// whose |p - p_ref| exceeds one of them along a world axis has lost control (m).
    pub error_box_m: [f64; 3],
    /// Largest angle between body z and world Z before the vehicle counts as tumbled (rad).
    pub max_tilt: f64,
}

impl FlightLimits {
    /// Whether a vehicle at `position` is outside the box around `reference`.
    pub fn outside(&self, position: &Vector3<f64>, reference: &Vector3<f64>) -> bool {
        (0..3).any(|i| {
            let off = (position[i] - reference[i]).abs();
            off.is_nan() || off > self.error_box_m[i]
        })
    }
}

/// Everything of a flight that is not the model: gains and limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightConfig {
    /// Pitch loop and reference, both controllers.
    pub pitch: PitchGains,
    /// Steering, both controllers.
    pub steer: SteerGains,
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
        let c: FlightConfig = toml::from_str(text).map_err(|e| toml_error::<FlightConfig>(text, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Parses and checks a complete flight config given as JSON.
    pub fn from_json_str(text: &str) -> Result<Self, Error> {
        let c: FlightConfig = serde_json::from_str(text).map_err(|e| json_error::<FlightConfig>(text, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Loads a flight config (TOML) from a file, over the shipped defaults: a section or a
    /// key that the file leaves out keeps its default, so a file may hold only the gains it
    /// changes (as a `Params` file may).
    pub fn from_path(path: &std::path::Path) -> Result<Self, Error> {
        let text =
            std::fs::read_to_string(path).map_err(|e| Error::Config(format!("cannot read {}: {e}", path.display())))?;
        Self::default().with_toml_str(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))
    }

    /// This config with what a TOML document sets: a section or a key that the document
    /// leaves out keeps this config's value. The result is checked.
    pub fn with_toml_str(&self, text: &str) -> Result<Self, Error> {
        let doc: toml::Table = toml::from_str(text).map_err(|e| toml_error::<FlightConfig>(text, e))?;
        let mut whole = toml::Value::try_from(self).expect("a flight config serialises to TOML");
        merge_toml(&mut whole, &toml::Value::Table(doc));
        let c: FlightConfig = whole.try_into().map_err(|e| toml_error::<FlightConfig>(text, e))?;
        c.validate()?;
        Ok(c)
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
        let doc = serde_json::Value::Object(map);
        let c: FlightConfig = serde_json::from_value(doc.clone()).map_err(|e| value_error::<FlightConfig>(&doc, e))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks that every number is finite and every limit is in its range, naming the
    /// field, its value and the range at fault.
    pub fn validate(&self) -> Result<(), Error> {
        let (p, st, m, s, l) = (&self.pitch, &self.steer, &self.mim, &self.scfm, &self.limits);
        let finite: Vec<(String, f64)> = [
            ("pitch.kp", p.kp),
            ("pitch.kd", p.kd),
            ("steer.mim_yaw", st.mim_yaw),
            ("steer.scfm_yaw", st.scfm_yaw),
            ("mim.lift_ff", m.lift_ff),
            ("mim.thrust_ff", m.thrust_ff),
            ("scfm.lift_ff", s.lift_ff),
            ("scfm.thrust_ff", s.thrust_ff),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .chain(m.lift.iter().enumerate().map(|(i, &v)| (format!("mim.lift[{i}]"), v)))
        .chain(m.thrust.iter().enumerate().map(|(i, &v)| (format!("mim.thrust[{i}]"), v)))
        .chain(s.lift.iter().enumerate().map(|(i, &v)| (format!("scfm.lift[{i}]"), v)))
        .chain(s.thrust.iter().enumerate().map(|(i, &v)| (format!("scfm.thrust[{i}]"), v)))
        .collect();
        for (name, v) in &finite {
            if !v.is_finite() {
                return Err(Error::Invalid(format!("flight config: {name} = {v} must be finite")));
            }
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        let ranged: Vec<(String, f64, Range, &'static str)> = [
            ("pitch.bias_max", p.bias_max, Range::Open(0.0, half_pi), "rad"),
            ("pitch.ref_max", p.ref_max, Range::Open(0.0, half_pi), "rad"),
            ("pitch.thrust_share", p.thrust_share, Range::Closed(0.0, 1.0), "1"),
            ("steer.deadband", st.deadband, Range::Closed(0.0, half_pi), "rad"),
            ("steer.min_distance_m", st.min_distance_m, Range::NonNegative, "m"),
            ("steer.yaw_share", st.yaw_share, Range::Closed(0.0, 1.0), "1"),
            ("steer.mim_roll", st.mim_roll, Range::NonNegative, "1/rad"),
            ("steer.mim_roll_dk", st.mim_roll_dk, Range::NonNegative, "1/rad"),
            ("steer.mim_lateral[0]", st.mim_lateral[0], Range::NonNegative, "rad/m"),
            ("steer.mim_lateral[1]", st.mim_lateral[1], Range::NonNegative, "rad*s/m"),
            ("steer.mim_roll_max", st.mim_roll_max, Range::Open(0.0, half_pi), "rad"),
            ("scfm.omega_min", s.omega_min, Range::Positive, "rad/s"),
            ("scfm.omega_max", s.omega_max, Range::Positive, "rad/s"),
            ("scfm.split_min", s.split_min, Range::Open(0.0, 1.0), "1"),
            ("scfm.split_max", s.split_max, Range::Open(0.0, 1.0), "1"),
            ("limits.max_tilt", l.max_tilt, Range::Closed(0.0, std::f64::consts::PI), "rad"),
        ]
        .into_iter()
        .map(|(k, v, r, u)| (k.to_owned(), v, r, u))
        .chain(
            l.error_box_m
                .iter()
                .enumerate()
                .map(|(i, &v)| (format!("limits.error_box_m[{i}]"), v, Range::Positive, "m")),
        )
        .collect();
        for (name, v, range, unit) in ranged {
            check_field(&format!("flight config: {name}"), v, range, unit)?;
        }
        let ordered = [
            ("scfm.omega_min < scfm.omega_max", s.omega_min, s.omega_max),
            ("scfm.split_min < scfm.split_max", s.split_min, s.split_max),
        ];
        for (rule, lo, hi) in ordered {
            if lo >= hi {
                return Err(Error::Invalid(format!("flight config: {rule} does not hold ({lo} >= {hi})")));
            }
        }
        Ok(())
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
        let share = DEFAULT_FLIGHT_TOML.replace("thrust_share = 0.5", "thrust_share = 1.5");
        let msg = FlightConfig::from_toml_str(&share).unwrap_err().to_string();
        assert!(msg.contains("pitch.thrust_share = 1.5") && msg.contains("[0, 1]"), "{msg}");
        let unknown = format!("{DEFAULT_FLIGHT_TOML}\n[extra]\nx = 1\n");
        assert!(FlightConfig::from_toml_str(&unknown).is_err());
    }

    #[test]
    fn a_partial_file_changes_only_what_it_sets() {
        // A first user's file: `flapmav fly --gains` with one key refused "missing field
        // `deadband`"; the config file of the vehicle's parameters merged a partial file.
        let base = FlightConfig::default();
        let c = base.with_toml_str("[steer]\nmim_roll_dk = 5.0\n").unwrap();
        assert_eq!(c.steer.mim_roll_dk, 5.0);
        let mut expect = base.clone();
        expect.steer.mim_roll_dk = 5.0;
        assert_eq!(c, expect);
        assert_eq!(base.with_toml_str("").unwrap(), base);
        let e = base.with_toml_str("[steer]\nmim_roll_dk = \"x\"\n").unwrap_err().to_string();
        assert!(e.contains("steer.mim_roll_dk") && e.contains("invalid type"), "{e}");
        let e = base.with_toml_str("[steer]\nmim_rol_dk = 1.0\n").unwrap_err().to_string();
        assert!(e.contains("unknown field `mim_rol_dk`"), "{e}");
        let e = base.with_toml_str("[extra]\nx = 1\n").unwrap_err().to_string();
        assert!(e.contains("unknown field `extra`"), "{e}");
        let e = base.with_toml_str("[pitch]\nthrust_share = 1.5\n").unwrap_err().to_string();
        assert!(e.contains("pitch.thrust_share = 1.5") && e.contains("[0, 1]"), "{e}");
    }

    #[test]
    fn a_section_with_a_value_of_the_wrong_type_is_refused_by_name() {
        // Found from Python: FlightConfig(pitch={"kp": "x"}) said "config: invalid type:
        // string \"x\", expected f64", naming no field.
        let c = FlightConfig::default();
        let mut pitch = serde_json::to_value(&c.pitch).unwrap();
        pitch["kp"] = serde_json::json!("x");
        let e = c.with_sections([("pitch".to_owned(), pitch)]).unwrap_err().to_string();
        assert!(e.starts_with("config: pitch.kp: invalid type: string"), "{e}");
        let e = c.with_sections([("pitch".to_owned(), serde_json::json!({"kp": 1.0}))]).unwrap_err().to_string();
        assert!(e.contains("missing field"), "{e}");
    }

    #[test]
    fn a_nan_omega_max_is_refused_by_name() {
        // Found by tests/properties.rs: scfm.omega_max = NaN passed (NaN fails every
        // comparison, so omega_min < omega_max did not catch it) and SCFM's clamp panicked.
        for bad in ["nan", "inf", "-1.0", "0.0"] {
            let text = DEFAULT_FLIGHT_TOML.replace("omega_max = 179.0707812546182", &format!("omega_max = {bad}"));
            let e = FlightConfig::from_toml_str(&text).unwrap_err().to_string();
            assert!(e.starts_with("flight config: scfm.omega_max = ") && e.contains("(0, inf) rad/s"), "{e}");
        }
    }
}
