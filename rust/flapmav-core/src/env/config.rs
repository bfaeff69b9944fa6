//! The settings of an environment: one field table (meaning, unit, default and range of
//! every setting, written once), and the choices the settings name: the task (a row of the
//! task registry, [`crate::task`], re-exported here), the actuation (the controllers', in
//! [`crate::control`], re-exported here) and the autoreset mode.

use std::f64::consts::PI;

pub use crate::control::Actuation;
use crate::control::{ControllerSpec, CONTROLLER_NAMES};
use crate::error::{Error, Range};
use crate::fields::{checked_by_serde, field_table, FieldInfo, Table};
pub use crate::task::Task;

use super::randomize::{Spreads, RANDOMIZABLE};

/// The version of every environment, the `-v<N>` of its id. It goes up whenever an
/// environment returns something else for the same seed and actions:
/// - v1: the observation holds the reference's velocity and acceleration (the baselines'
///   pitch reference needs them); the flight box follows the reference; the baselines'
///   actions come from the pitch reference, force feed-forward and steering of
///   `control`; every episode ends exactly on its duration; the Turn task; the stroke
///   power integrated across its sign changes, and 70 substeps per cycle by default.
/// - v2: the SCFM actuation, relative airflow and unequal splits run on the lane kernel
///   (per-vehicle stroke timing), no longer on the plain stepper: their numbers change by
///   rounding (about 1e-14 relative in the rewards). The default impedance actuation in
///   hover airflow returns the same bits as v1.
/// - v3: the zero action is hover (k_op, psi0 = 0, beta_phi = 0, the nominal stroke): the
///   action map is linear on each side of 0, onto [low, hover] and [hover, high] (it mapped
///   0 onto the middle of each range, 6.3e-3 N*m/rad for k_rot); `tracking_error_m` in the
///   info is |p - p_ref| itself, no longer capped at `max_error_m` (the reward still is);
///   the cut-short last cycle of an episode runs on the lane kernel too (a change by
///   rounding where the stroke frequency does not divide the duration, as under SCFM).
/// - v4: the reward's position term has a second, fine kernel (`w_precision`,
///   `precision_scale_m` = 2 cm): a centimetre of error costs 0.24 a step, as much as 12 %
///   more power at the new default `w_energy` = 2 (it cost 0.04, next to an energy term of
///   0.5); the energy term counts the energy above hover's (0 while hovering), so that a
///   large energy weight does not make ending an episode early pay; RandomWaypoints
///   flies 3-D paths that need turns (Y no longer 0) and, one episode in four, a dash:
///   forward flight to 2-10 m/s.
///
/// A new task (a row of [`crate::task::TASKS`]) is a new environment id that leaves the
/// others' returns alone: it does not change the version.
pub const ENV_VERSION: u32 = 4;

checked_by_serde!(Actuation);

/// How a vector of environments resets finished episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// Never (a single environment; stepping a finished episode is an error).
    Disabled,
    /// On the step after the one that ended the episode, which then returns the reset
    /// observation with reward 0 and ignores the action (Gymnasium's default).
    NextStep,
    /// On the step that ends the episode: it returns the reset observation, and the final
    /// one separately.
    SameStep,
}

impl Autoreset {
    /// Every mode with its name.
    pub const ALL: [(&'static str, Autoreset); 3] =
        [("disabled", Autoreset::Disabled), ("next_step", Autoreset::NextStep), ("same_step", Autoreset::SameStep)];

    /// The mode of a name: "disabled", "next_step" or "same_step".
    pub fn from_name(name: &str) -> Result<Self, Error> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, a)| a).ok_or_else(|| {
            Error::Invalid(format!("autoreset = {name:?} is not one of \"disabled\", \"next_step\", \"same_step\""))
        })
    }
}

field_table! {
    /// The settings of an environment (see [`super`] for the reward and the episode's end).
    ///
    /// Every field has a default. Names carry their unit, as every reported quantity does
    /// (crate docs); angles are radians.
    #[allow(non_snake_case)]
    pub struct EnvConfig, table ENV_FIELDS;
    /// The task: which reference the episodes fly.
    task: Task = Task::HOVER, "1", Task::RANGE;
    /// What the action commands: "impedance" (k_rot, psi0, beta_phi) or "scfm" (omega, delta, beta_phi).
    actuation: Actuation = Actuation::Impedance, "1", Range::OneOf("\"impedance\", \"scfm\"");
    /// Stroke cycles per step: one action is held this long.
    cycles_per_step: u32 = 1, "1", Range::Whole(1, 1000);
    /// Episode length; none: the maneuver's own.
    duration_s: Option<f64> = None, "s", Range::Positive;
    /// Reward for each step under control.
    w_alive: f64 = 2.0, "1", Range::NonNegative;
    /// Largest penalty of the position error.
    w_position: f64 = 1.0, "1", Range::NonNegative;
    /// Position error at which its penalty reaches 63 % of w_position.
    position_scale_m: f64 = 0.25, "m", Range::Positive;
    /// Largest penalty of the fine position kernel, which makes centimetres count.
    w_precision: f64 = 0.5, "1", Range::NonNegative;
    /// Position error at which the fine kernel's penalty reaches 63 % of w_precision.
    precision_scale_m: f64 = 0.02, "m", Range::Positive;
    /// Largest penalty of the velocity error.
    w_velocity: f64 = 0.2, "1", Range::NonNegative;
    /// Velocity error at which its penalty reaches 63 % of w_velocity.
    velocity_scale_mps: f64 = 1.0, "m/s", Range::Positive;
    /// Reward weight of the energy above hover's, per unit of hover energy of the step.
    w_energy: f64 = 2.0, "1", Range::NonNegative;
    /// Initial position offset, uniform in +-this along X and Z.
    init_position_m: f64 = 0.02, "m", Range::Closed(0.0, MAX_OFFSET);
    /// Initial velocity offset, uniform in +-this along X and Z.
    init_velocity_mps: f64 = 0.05, "m/s", Range::Closed(0.0, MAX_OFFSET);
    /// Initial pitch offset, uniform in +-this.
    init_pitch: f64 = 2f64.to_radians(), "rad", Range::Closed(0.0, PI / 4.0);
    /// Whether the initial offsets also act along Y. The baselines do not control the
    /// lateral axis, so a lateral offset would drift uncorrected; off by default so that they
    /// are scored on what they control.
    init_lateral: bool = false, "1", Range::OneOf("true, false");
    /// Standard deviation of a steady force on the body, drawn per episode and axis.
    disturbance_force_N: f64 = 0.0, "N", Range::NonNegative;
    /// Standard deviation of a gust force, drawn per step and axis.
    gust_force_N: f64 = 0.0, "N", Range::NonNegative;
    /// Standard deviation of a steady torque, drawn per episode and axis.
    disturbance_torque_Nm: f64 = 0.0, "N*m", Range::NonNegative;
    /// The vehicle's parameters drawn anew at each reset, per sub-environment (domain
    /// randomisation, [`super::randomize`]): {name: spread}, each parameter uniform in
    /// (1 - spread, 1 + spread) times its value (a spread in [0, 1)), or {name: [lo, hi]},
    /// uniform in (lo, hi) times its value (equal ends: a fixed model error). None by default.
    randomize: Spreads = Spreads::default(), "1 (relative)", Range::Names(&RANDOMIZABLE);
    /// Standard deviation of the white noise on the sensed position, per step and axis
    /// ([`super::sensing`]).
    noise_position_m: f64 = 0.0, "m", Range::NonNegative;
    /// Standard deviation of the white noise on the sensed mean velocity, per step and axis.
    noise_velocity_mps: f64 = 0.0, "m/s", Range::NonNegative;
    /// Standard deviation of the white noise on the sensed attitude: a rotation in body axes, per step and axis.
    noise_attitude: f64 = 0.0, "rad", Range::Closed(0.0, PI / 4.0);
    /// Standard deviation of the white noise on the sensed mean body rates, per step and axis.
    noise_rates: f64 = 0.0, "rad/s", Range::NonNegative;
    /// Standard deviation of the sensed position's bias, drawn per episode and axis.
    bias_position_m: f64 = 0.0, "m", Range::NonNegative;
    /// Standard deviation of the sensed mean velocity's bias, drawn per episode and axis.
    bias_velocity_mps: f64 = 0.0, "m/s", Range::NonNegative;
    /// Standard deviation of the sensed attitude's bias (a rotation in body axes), drawn per episode and axis.
    bias_attitude: f64 = 0.0, "rad", Range::Closed(0.0, PI / 4.0);
    /// Standard deviation of the sensed mean body rates' bias, drawn per episode and axis.
    bias_rates: f64 = 0.0, "rad/s", Range::NonNegative;
    /// Steps by which the observation lags: each step returns the reading of this many steps
    /// before (a step is cycles_per_step stroke cycles, 40 ms by default).
    obs_delay_steps: u32 = 0, "steps", Range::Whole(0, 1000);
    /// Steps by which the actuation lags: each step applies the command of this many steps
    /// before (hover's until the first arrives).
    action_delay_steps: u32 = 0, "steps", Range::Whole(0, 1000);
    /// Look-ahead times of the reference preview.
    preview_s: [f64; 3] = [0.2, 0.5, 1.0], "s", Range::NonNegative;
    /// A tracking error beyond this loses control.
    max_error_m: f64 = 2.0, "m", Range::Positive;
    /// The baseline controller that the action corrects, or none (the action is the command).
    /// With a baseline (whose actuation must be this environment's), each normalised command
    /// is the baseline's own action on the step's observation, as `baseline_actions` gives it,
    /// plus `residual_fraction` times the agent's action, held to [-1, 1]: the zero action
    /// flies the baseline.
    residual: Option<String> = None, "1", Range::Names(&CONTROLLER_NAMES);
    /// How far a residual action moves each normalised command (whose range is [-1, 1]) at
    /// its +-1: the correction's bound, as a fraction of the half-range on either side of hover.
    residual_fraction: f64 = 0.25, "1", Range::Closed(0.0, 1.0);
}

/// Settings renamed when the names took their units: (old name, new name). The old names
/// still work in Python, with a deprecation warning.
pub const DEPRECATED_NAMES: [(&str, &str); 4] = [
    ("duration", "duration_s"),
    ("disturbance_force", "disturbance_force_N"),
    ("gust_force", "gust_force_N"),
    ("disturbance_torque", "disturbance_torque_Nm"),
];

impl Table for EnvConfig {
    const FIELDS: &'static [FieldInfo] = ENV_FIELDS;
    const NOUN: &'static str = "environment argument";

    fn validate(&self) -> Result<(), Error> {
        self.check_fields()?;
        if let Some(name) = &self.residual {
            let flies = ControllerSpec::named(name)?.actuation;
            if flies != self.actuation {
                return Err(Error::Invalid(format!(
                    "residual = {name:?} commands the {:?} actuation, not actuation = {:?}; set actuation = {:?}",
                    flies.name(),
                    self.actuation.name(),
                    flies.name()
                )));
            }
        }
        Ok(())
    }
}

/// The largest initial offset (half the width of its uniform draw), far past any flight: beyond
/// about 9e307 the draw panicked, and beyond about 1e154 the tracking error |p - p_ref|
/// overflowed to an infinite reward term and info (its square does), and beyond 3.4e38 the
/// f32 observation did.
pub const MAX_OFFSET: f64 = 1e9;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_the_table_names_every_field_in_order() {
        let c = EnvConfig::default();
        c.validate().unwrap();
        let keys: Vec<String> = c.to_map().keys().cloned().collect();
        let names: Vec<&str> = ENV_FIELDS.iter().map(|f| f.name).collect();
        assert_eq!(keys, names);
        for (old, new) in DEPRECATED_NAMES {
            assert!(names.contains(&new) && !names.contains(&old));
        }
    }

    #[test]
    fn bad_settings_are_named() {
        let c = EnvConfig { init_pitch: 1.0, ..EnvConfig::default() };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("init_pitch = 1.0 rad") && e.contains("[0, 45] deg"), "{e}");
        let c = EnvConfig { preview_s: [0.1, -0.2, 0.3], ..EnvConfig::default() };
        assert!(c.validate().unwrap_err().to_string().starts_with("preview_s = -0.2 s"));
        assert!(Autoreset::from_name("sometimes").unwrap_err().to_string().contains("next_step"));
        for (name, mode) in Autoreset::ALL {
            assert_eq!(Autoreset::from_name(name).unwrap(), mode);
        }
    }

    #[test]
    fn a_residual_names_a_controller_of_the_environments_actuation() {
        let scfm = EnvConfig { residual: Some("scfm".into()), actuation: Actuation::Scfm, ..EnvConfig::default() };
        scfm.validate().unwrap();
        EnvConfig { residual: Some("mim".into()), ..EnvConfig::default() }.validate().unwrap();
        let e = EnvConfig { residual: Some("pid".into()), ..EnvConfig::default() }.validate().unwrap_err().to_string();
        assert_eq!(e, "residual = \"pid\" is not one of \"mim\", \"scfm\"");
        let e = EnvConfig { residual: Some("scfm".into()), ..EnvConfig::default() }.validate().unwrap_err().to_string();
        assert_eq!(
            e,
            "residual = \"scfm\" commands the \"scfm\" actuation, not actuation = \"impedance\"; set actuation = \"scfm\""
        );
        let e = EnvConfig { residual_fraction: 1.5, ..EnvConfig::default() }.validate().unwrap_err().to_string();
        assert!(e.starts_with("residual_fraction = 1.5 is outside the allowed range [0, 1]"), "{e}");
    }

    #[test]
    fn an_offset_too_wide_to_draw_from_is_refused_by_name() {
        // Found by tests/properties.rs: init_position_m = 1.8e308 passed and reset() panicked
        // in the uniform draw ("range overflow"); 1e300 gave an infinite tracking error.
        let c = EnvConfig { init_position_m: f64::MAX, ..EnvConfig::default() };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.starts_with("init_position_m = 1.7976931348623157e308 m is outside the allowed range [0, "), "{e}");
        let c = EnvConfig { init_velocity_mps: 1e308, ..EnvConfig::default() };
        assert!(c.validate().unwrap_err().to_string().starts_with("init_velocity_mps = 1e308 m/s"));
        let widest = EnvConfig { init_position_m: MAX_OFFSET, init_velocity_mps: MAX_OFFSET, ..EnvConfig::default() };
        let (p, f) = (crate::Params::default(), crate::control::FlightConfig::default());
        let mut env = super::super::BatchEnv::new(p, f, widest, 1, Autoreset::Disabled).unwrap();
        let mut obs = [0f32; super::super::OBS_DIM];
        env.reset(&[Some(3)], &mut obs).unwrap();
    }

    #[test]
    fn task_and_actuation_names_are_the_serde_names() {
        for t in Task::ALL {
            assert_eq!(serde_json::to_value(t).unwrap(), serde_json::Value::String(t.name().into()));
        }
        for a in crate::control::CONTROLLERS.iter().map(|c| c.actuation) {
            assert_eq!(serde_json::to_value(a).unwrap(), serde_json::Value::String(a.name().into()));
        }
    }
}
