//! The reward, each of its terms reported, and the episode's end: what terminates (control
//! lost) and what truncates (the end of the maneuver).

use serde::{Deserialize, Serialize};

use crate::control::FlightLimits;
use crate::error::Error;
use crate::maneuver::Maneuver;
use crate::params::Params;
use crate::vehicle::{reached, VehicleState};

use super::config::EnvConfig;

/// What one step reports besides observation and reward, per sub-environment. The names
/// carry their units, as every reported quantity does (crate docs); [`INFO_FIELDS`] tables
/// them in the order of [`StepInfo::values`].
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// w_alive, or 0 on the step that loses control.
    pub reward_alive: f64,
    /// -w_position (1 - exp(-e / position_scale_m)) - w_precision (1 - exp(-e / precision_scale_m)),
    /// e = min(|p - p_ref|, max_error_m).
    pub reward_position: f64,
    /// -w_velocity (1 - exp(-|v - v_ref| / velocity_scale_mps)).
    pub reward_velocity: f64,
    /// -w_energy (E_step / (P_hover dt) - 1): the energy above hover's.
    pub reward_energy: f64,
    /// Energy of the step (J), §4.
    pub energy_J: f64,
    /// |p - p_ref| at the end of the step (m).
    pub tracking_error_m: f64,
    /// Flight time at the end of the step (s).
    pub time_s: f64,
    /// Whether the step lost control.
    pub lost_control: bool,
    /// Energy of the whole episode (J); set on the step that ends it, else 0.
    pub episode_energy_J: f64,
    /// Steps of the episode so far.
    pub episode_steps: u64,
    /// RMS tracking error of the episode (m); set on the step that ends it, else 0.
    pub episode_rms_error_m: f64,
}

/// The type of an info value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A real number.
    Float,
    /// A flag (0 or 1 in [`StepInfo::values`]).
    Bool,
    /// A count.
    Int,
}

impl Kind {
    /// Its name: "float", "bool" or "int".
    pub fn name(self) -> &'static str {
        match self {
            Kind::Float => "float",
            Kind::Bool => "bool",
            Kind::Int => "int",
        }
    }
}

/// One entry of [`INFO_FIELDS`].
#[derive(Clone, Copy, Debug)]
pub struct InfoField {
    /// The field of [`StepInfo`], and its key in Python's `info`.
    pub name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Its type.
    pub kind: Kind,
    /// Whether it describes the whole episode (reported on the step that ends it).
    pub episode: bool,
    /// Its meaning.
    pub doc: &'static str,
    /// Its value, as a number.
    pub get: fn(&StepInfo) -> f64,
}

const fn field(
    name: &'static str,
    unit: &'static str,
    kind: Kind,
    episode: bool,
    doc: &'static str,
    get: fn(&StepInfo) -> f64,
) -> InfoField {
    InfoField { name, unit, kind, episode, doc, get }
}

/// One term of the reward: a row of [`REWARD_TERMS`].
#[derive(Clone, Copy, Debug)]
pub struct RewardTerm {
    /// The field of [`StepInfo`] that reports it, and its key in Python's `info`.
    pub name: &'static str,
    /// The settings of [`EnvConfig`] it reads: its weights and scales.
    pub settings: &'static [&'static str],
    /// Its value per step, as text: the doc of its entry of [`INFO_FIELDS`] (the
    /// [`StepInfo`] field's doc says the same, held to it by a test).
    pub formula: &'static str,
    /// What it is for, in a line.
    pub doc: &'static str,
    /// Its value in an info.
    pub get: fn(&StepInfo) -> f64,
}

/// The terms of the reward, in the order of [`StepInfo::reward`]'s sum (MODEL.md §4 for the
/// energy E_step; P_hover is the hover power of both wings at k_op).
pub const REWARD_TERMS: [RewardTerm; 4] = [
    RewardTerm {
        name: "reward_alive",
        settings: &["w_alive"],
        formula: "w_alive, or 0 on the step that loses control",
        doc: "what a step under control earns",
        get: |i| i.reward_alive,
    },
    RewardTerm {
        name: "reward_position",
        settings: &["w_position", "position_scale_m", "w_precision", "precision_scale_m", "max_error_m"],
        formula: "-w_position (1 - exp(-e / position_scale_m)) - w_precision (1 - exp(-e / precision_scale_m)), e = min(|p - p_ref|, max_error_m)",
        doc: "two kernels: the coarse one pulls the vehicle back from afar, the fine one makes centimetres count",
        get: |i| i.reward_position,
    },
    RewardTerm {
        name: "reward_velocity",
        settings: &["w_velocity", "velocity_scale_mps"],
        formula: "-w_velocity (1 - exp(-|v - v_ref| / velocity_scale_mps))",
        doc: "the velocity error against the reference's",
        get: |i| i.reward_velocity,
    },
    RewardTerm {
        name: "reward_energy",
        settings: &["w_energy"],
        formula: "-w_energy (E_step / (P_hover dt) - 1)",
        doc: "the energy above hover's (MODEL.md §4): 0 while hovering",
        get: |i| i.reward_energy,
    },
];

/// The entry of [`INFO_FIELDS`] of a reward term: its doc is the term's formula.
const fn term_field(t: &RewardTerm) -> InfoField {
    field(t.name, "1", Kind::Float, false, t.formula, t.get)
}

/// The fields of [`StepInfo`], in the order of [`StepInfo::values`].
pub const INFO_FIELDS: [InfoField; 11] = [
    term_field(&REWARD_TERMS[0]),
    term_field(&REWARD_TERMS[1]),
    term_field(&REWARD_TERMS[2]),
    term_field(&REWARD_TERMS[3]),
    field("energy_J", "J", Kind::Float, false, "energy of the step (MODEL.md §4)", |i| i.energy_J),
    field("tracking_error_m", "m", Kind::Float, false, "|p - p_ref| at the end of the step", |i| i.tracking_error_m),
    field("time_s", "s", Kind::Float, false, "flight time at the end of the step", |i| i.time_s),
    field("lost_control", "1", Kind::Bool, false, "whether the step lost control", |i| {
        f64::from(u8::from(i.lost_control))
    }),
    field("episode_energy_J", "J", Kind::Float, true, "energy of the whole episode", |i| i.episode_energy_J),
    field("episode_steps", "1", Kind::Int, true, "steps of the episode", |i| i.episode_steps as f64),
    field("episode_rms_error_m", "m", Kind::Float, true, "RMS tracking error of the episode", |i| {
        i.episode_rms_error_m
    }),
];

impl StepInfo {
    /// Every value as a number, in the order of [`INFO_FIELDS`].
    pub fn values(&self) -> [f64; INFO_FIELDS.len()] {
        INFO_FIELDS.map(|f| (f.get)(self))
    }

    /// Writes `infos` as rows of [`StepInfo::values`] into `out` (`infos.len()` rows of
    /// `INFO_FIELDS.len()` values).
    pub fn write_rows(infos: &[StepInfo], out: &mut [f64]) -> Result<(), Error> {
        let width = INFO_FIELDS.len();
        if out.len() != infos.len() * width {
            return Err(Error::Invalid(format!("info must be {} x {width}, got {} values", infos.len(), out.len())));
        }
        for (row, info) in out.chunks_mut(width).zip(infos) {
            row.copy_from_slice(&info.values());
        }
        Ok(())
    }

    /// The reward: the sum of the four terms ([`REWARD_TERMS`]).
    pub fn reward(&self) -> f64 {
        self.reward_alive + self.reward_position + self.reward_velocity + self.reward_energy
    }
}

/// Whether a vehicle that reached `state` flying `maneuver` has lost control: a non-finite
/// state, a tilt past the limit, the flight box around the reference left, or a tracking
/// error over `max_error_m`.
pub(crate) fn lost_control(cfg: &EnvConfig, limits: &FlightLimits, state: &VehicleState, maneuver: &Maneuver) -> bool {
    let reference = maneuver.reference(state.time).position;
    let error = (state.position - reference).norm();
    let out_of_box = limits.outside(&state.position, &reference);
    !state.is_finite() || state.tilt() > limits.max_tilt || out_of_box || error.is_nan() || error > cfg.max_error_m
}

/// The reward terms of a step that started at `before`, the state's clock (s) and cumulative
/// energy (J) then, and ended in `state`; `p_hover` is the hover power of both wings (W).
/// The episode fields are left at 0.
pub(crate) fn score(
    cfg: &EnvConfig,
    p_hover: f64,
    before: (f64, f64),
    state: &VehicleState,
    maneuver: &Maneuver,
    lost: bool,
) -> StepInfo {
    let dt = state.time - before.0;
    let r = maneuver.reference(state.time);
    let error = (state.position - r.position).norm();
    let error_rate = (state.mean_velocity - r.velocity).norm().min(100.0);
    let energy = state.energy.total() - before.1;
    StepInfo {
        reward_alive: if lost { 0.0 } else { cfg.w_alive },
        // Two kernels: the coarse one pulls back from afar, the fine one makes centimetres
        // count. Both saturate: an error beyond max_error_m ends the episode anyway.
        reward_position: {
            let e = error.min(cfg.max_error_m);
            cfg.w_position * (-e / cfg.position_scale_m).exp_m1()
                + cfg.w_precision * (-e / cfg.precision_scale_m).exp_m1()
        },
        reward_velocity: -cfg.w_velocity * -(-error_rate / cfg.velocity_scale_mps).exp_m1(),
        // Above hover's, so that the term is 0 while hovering and a large weight does not make
        // an early end pay (a step under control is worth w_alive less bounded penalties).
        reward_energy: if dt > 0.0 { -cfg.w_energy * (energy / (p_hover * dt) - 1.0) } else { 0.0 },
        energy_J: energy,
        tracking_error_m: error,
        time_s: state.time,
        lost_control: lost,
        ..StepInfo::default()
    }
}

/// The end of an episode flying `maneuver` (s): its duration, or the maneuver's.
pub(crate) fn end_time(cfg: &EnvConfig, maneuver: &Maneuver) -> f64 {
    cfg.duration_s.unwrap_or(maneuver.duration)
}

/// Whether an episode under control ends at `state` with the end of its maneuver (or of
/// `duration_s`), to rounding ([`crate::vehicle::reached`]); its last cycle is cut short to
/// end there, so every episode lasts exactly its duration.
pub(crate) fn truncated(cfg: &EnvConfig, p: &Params, state: &VehicleState, maneuver: &Maneuver) -> bool {
    reached(p, state.time, end_time(cfg, maneuver))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_info_table_names_the_fields_in_order() {
        let keys: Vec<String> = match serde_json::to_value(StepInfo::default()).unwrap() {
            serde_json::Value::Object(m) => m.keys().cloned().collect(),
            _ => unreachable!(),
        };
        assert_eq!(keys, INFO_FIELDS.iter().map(|f| f.name.to_owned()).collect::<Vec<_>>());
        let info = StepInfo { episode_steps: 7, lost_control: true, ..StepInfo::default() };
        let at = |name: &str| INFO_FIELDS.iter().position(|f| f.name == name).unwrap();
        assert_eq!((info.values()[at("lost_control")], info.values()[at("episode_steps")]), (1.0, 7.0));
    }

    #[test]
    fn the_reward_terms_are_the_reward_and_their_formulas_its_docs() {
        let info = StepInfo {
            reward_alive: 2.0,
            reward_position: -0.3,
            reward_velocity: -0.07,
            reward_energy: 0.11,
            ..StepInfo::default()
        };
        assert_eq!(REWARD_TERMS.iter().map(|t| (t.get)(&info)).sum::<f64>(), info.reward());
        let settings: Vec<&str> = super::super::ENV_FIELDS.iter().map(|f| f.name).collect();
        // The docs of StepInfo's fields, from this file: each term's starts with its formula.
        let source = include_str!("reward.rs");
        let block = source.split("pub struct StepInfo {").nth(1).and_then(|b| b.split("\n}").next()).unwrap();
        let mut doc = String::new();
        let mut docs = std::collections::HashMap::new();
        for line in block.lines().map(str::trim) {
            if let Some(text) = line.strip_prefix("///") {
                doc = format!("{doc} {}", text.trim()).trim().to_owned();
            } else if let Some(field) = line.strip_prefix("pub ").and_then(|l| l.split(':').next()) {
                docs.insert(field.to_owned(), std::mem::take(&mut doc));
            }
        }
        for (t, f) in REWARD_TERMS.iter().zip(&INFO_FIELDS) {
            assert_eq!((f.name, f.doc, f.kind), (t.name, t.formula, Kind::Float));
            assert!(docs[t.name].starts_with(t.formula), "StepInfo::{}: {:?} != {:?}", t.name, docs[t.name], t.formula);
            for s in t.settings {
                assert!(settings.contains(s), "{}: {s} is not a setting", t.name);
                assert!(t.formula.contains(s), "{}: the formula does not name {s}", t.name);
            }
            assert!(!t.doc.is_empty() && !t.doc.contains('\n'));
        }
    }

    #[test]
    fn a_centimetre_counts_and_hovering_costs_no_energy_reward() {
        let cfg = EnvConfig::default();
        let maneuver = Maneuver::builtin("hover").unwrap();
        let p_hover = 2.0;
        let at = |dx: f64, energy: f64| {
            let p = Params::default();
            let mut s = VehicleState::hovering(&p, crate::trim::trim(&p).unwrap().k_op).unwrap();
            s.time = 0.04;
            s.position.x = dx;
            s.energy = crate::vehicle::Energy { stroke: energy, impedance: 0.0 };
            score(&cfg, p_hover, (0.0, 0.0), &s, &maneuver, false)
        };
        // The position penalty's slope at 0 is w_position / 0.25 + w_precision / 0.02 = 29 per m.
        let one_cm = -at(0.01, 0.0).reward_position;
        assert!((0.2..0.3).contains(&one_cm), "1 cm costs {one_cm}");
        assert!(-at(2.5, 0.0).reward_position <= cfg.w_position + cfg.w_precision);
        assert!(at(0.0, p_hover * 0.04).reward_energy.abs() < 1e-12, "hover power costs nothing");
        let more = -at(0.0, 1.1 * p_hover * 0.04).reward_energy;
        assert!((more - 0.1 * cfg.w_energy).abs() < 1e-12, "10 % more power costs {more}");
    }
}
