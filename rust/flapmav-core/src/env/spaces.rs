//! The observation and action layouts: named spans, the one source of every index. The
//! observation writer, the baselines' reader, the docs and the action scaling all use them;
//! no index is written as a literal anywhere else.
//!
//! Actions are normalised to [-1, 1] and mapped linearly onto the control ranges of
//! MODEL.md §2.4 and §6.

use nalgebra::Vector3;

use crate::control::{heading_pitch_roll, ControlInput, FlightConfig};
use crate::error::{check_field, Error, Range};
use crate::fields::Span;
use crate::maneuver::Maneuver;
use crate::params::Params;
use crate::vehicle::{CycleCommand, VehicleState, LEFT, RIGHT};
use crate::wing::ImpedanceCommand;

use super::config::{Actuation, EnvConfig};
use super::sensing::SensorError;

/// The observation's spans (all f32; world axes unless said).
pub mod obs {
    use crate::fields::Span;

    /// Position error p - p_ref.
    pub const POSITION_ERROR: Span =
        Span { name: "position_error_m", start: 0, len: 3, unit: "m", doc: "position error p - p_ref" };
    /// Velocity error over the last cycle.
    pub const VELOCITY_ERROR: Span = Span {
        name: "velocity_error_mps",
        start: POSITION_ERROR.end(),
        len: 3,
        unit: "m/s",
        doc: "mean velocity over the last stroke cycle minus v_ref",
    };
    /// The reference's velocity.
    pub const REF_VELOCITY: Span = Span {
        name: "ref_velocity_mps",
        start: VELOCITY_ERROR.end(),
        len: 3,
        unit: "m/s",
        doc: "the reference's velocity v_ref",
    };
    /// The reference's acceleration.
    pub const REF_ACCELERATION: Span = Span {
        name: "ref_acceleration_mps2",
        start: REF_VELOCITY.end(),
        len: 3,
        unit: "m/s^2",
        doc: "the reference's acceleration a_ref",
    };
    /// Attitude: the first two columns of the body-to-world rotation (no singularity).
    pub const ATTITUDE: Span = Span {
        name: "attitude",
        start: REF_ACCELERATION.end(),
        len: 6,
        unit: "1",
        doc: "first two columns of the body-to-world rotation matrix",
    };
    /// Mean body rates over the last cycle.
    pub const RATES: Span = Span {
        name: "rates",
        start: ATTITUDE.end(),
        len: 3,
        unit: "rad/s",
        doc: "mean body rates over the last cycle",
    };
    /// Filtered log10(k_rot / k_op) of each wing.
    pub const LOG10_KROT: Span = Span {
        name: "log10_krot_ratio",
        start: RATES.end(),
        len: 2,
        unit: "1",
        doc: "filtered log10(k_rot / k_op), right and left wing",
    };
    /// Filtered psi0 of each wing.
    pub const PSI0: Span =
        Span { name: "psi0", start: LOG10_KROT.end(), len: 2, unit: "rad", doc: "filtered psi0, right and left wing" };
    /// Filtered stroke bias.
    pub const BIAS: Span =
        Span { name: "bias", start: PSI0.end(), len: 1, unit: "rad", doc: "filtered stroke bias beta_phi" };
    /// Reference preview.
    pub const PREVIEW: Span = Span {
        name: "preview_m",
        start: BIAS.end(),
        len: 9,
        unit: "m",
        doc: "reference preview p_ref(t + tau) - p_ref(t), for the three tau of preview_s",
    };
}

/// Every span of an observation, in order.
pub const OBS_FIELDS: [Span; 10] = [
    obs::POSITION_ERROR,
    obs::VELOCITY_ERROR,
    obs::REF_VELOCITY,
    obs::REF_ACCELERATION,
    obs::ATTITUDE,
    obs::RATES,
    obs::LOG10_KROT,
    obs::PSI0,
    obs::BIAS,
    obs::PREVIEW,
];

/// Length of an observation.
pub const OBS_DIM: usize = obs::PREVIEW.end();

/// Writes the observation of a vehicle in `state` flying `maneuver` into `out` (OBS_DIM values),
/// its sensed quantities read with `error` if any ([`super::sensing`]).
pub(crate) fn observe(
    cfg: &EnvConfig,
    k_op: f64,
    state: &VehicleState,
    maneuver: &Maneuver,
    error: Option<&SensorError>,
    out: &mut [f32],
) {
    let sensed;
    let s = match error {
        None => state,
        Some(e) => {
            sensed = VehicleState {
                position: state.position + e.position,
                mean_velocity: state.mean_velocity + e.velocity,
                attitude: e.turn(&state.attitude),
                mean_rates: state.mean_rates + e.rates,
                ..state.clone()
            };
            &sensed
        }
    };
    let r = maneuver.reference(s.time);
    let rot = s.attitude.to_rotation_matrix();
    let m = rot.matrix();
    let mut v = [0.0f64; OBS_DIM];
    v[obs::POSITION_ERROR.indices()].copy_from_slice((s.position - r.position).as_slice());
    v[obs::VELOCITY_ERROR.indices()].copy_from_slice((s.mean_velocity - r.velocity).as_slice());
    v[obs::REF_VELOCITY.indices()].copy_from_slice(r.velocity.as_slice());
    v[obs::REF_ACCELERATION.indices()].copy_from_slice(r.acceleration.as_slice());
    v[obs::ATTITUDE.indices()].copy_from_slice(&[m[(0, 0)], m[(1, 0)], m[(2, 0)], m[(0, 1)], m[(1, 1)], m[(2, 1)]]);
    v[obs::RATES.indices()].copy_from_slice(s.mean_rates.as_slice());
    v[obs::LOG10_KROT.indices()]
        .copy_from_slice(&[s.wings[RIGHT].log10_krot - k_op.log10(), s.wings[LEFT].log10_krot - k_op.log10()]);
    v[obs::PSI0.indices()].copy_from_slice(&[s.wings[RIGHT].psi0, s.wings[LEFT].psi0]);
    v[obs::BIAS.start] = s.bias;
    for (ahead, tau) in v[obs::PREVIEW.indices()].chunks_mut(3).zip(cfg.preview_s) {
        ahead.copy_from_slice((maneuver.reference(s.time + tau).position - r.position).as_slice());
    }
    // A finite state can lie beyond f32's range (a vehicle flung away by a huge disturbance
    // or initial offset, which has lost control): its observation saturates at +-f32::MAX
    // rather than become infinite. Within f32's range the conversion is unchanged.
    for (o, x) in out.iter_mut().zip(v) {
        *o = (x as f32).clamp(-f32::MAX, f32::MAX);
    }
}

/// What a baseline sees, read back from an observation.
pub(crate) fn control_input(o: &[f32]) -> ControlInput {
    let get = |span: Span| -> Vec<f64> { o[span.indices()].iter().map(|&x| f64::from(x)).collect() };
    let vec3 = |v: &[f64]| Vector3::new(v[0], v[1], v[2]);
    let attitude = get(obs::ATTITUDE);
    let (col0, col1) = (vec3(&attitude[0..3]), vec3(&attitude[3..6]));
    let (log10_krot, psi0) = (get(obs::LOG10_KROT), get(obs::PSI0));
    let [heading, pitch, roll] = heading_pitch_roll(&col0, &col1);
    ControlInput {
        error: vec3(&get(obs::POSITION_ERROR)),
        error_rate: vec3(&get(obs::VELOCITY_ERROR)),
        ref_velocity: vec3(&get(obs::REF_VELOCITY)),
        ref_acceleration: vec3(&get(obs::REF_ACCELERATION)),
        heading,
        roll,
        pitch,
        pitch_rate: get(obs::RATES)[1],
        dk_filtered: 0.5 * (log10_krot[RIGHT] + log10_krot[LEFT]),
        psi0_filtered: 0.5 * (psi0[RIGHT] + psi0[LEFT]),
    }
}

/// One value of an action: the command it sets and the range that [-1, 1] maps onto, with
/// 0 on the hover command (k_op, psi0 = 0, beta_phi = 0, the nominal stroke), so that the
/// zero action hovers. The map is linear on each side of 0: [-1, 0] onto [low, hover] and
/// [0, 1] onto [hover, high].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionField {
    /// log10(k_rot) of a wing, over [log10 krot_min, log10 krot_max] (§2.4).
    Log10Krot(usize),
    /// psi0 of a wing, over [-psi0_max, psi0_max] (§2.4).
    Psi0(usize),
    /// The stroke bias beta_phi, over the pitch loop's [-bias_max, bias_max] (§6).
    Bias,
    /// The stroke frequency omega of both wings, over SCFM's [omega_min, omega_max] (§6).
    Omega,
    /// The split delta of a wing, over SCFM's [split_min, split_max] (§6).
    Split(usize),
}

const IMPEDANCE_ACTION: [ActionField; 5] = [
    ActionField::Log10Krot(RIGHT),
    ActionField::Log10Krot(LEFT),
    ActionField::Psi0(RIGHT),
    ActionField::Psi0(LEFT),
    ActionField::Bias,
];
const SCFM_ACTION: [ActionField; 4] =
    [ActionField::Omega, ActionField::Split(RIGHT), ActionField::Split(LEFT), ActionField::Bias];

impl Actuation {
    /// The action layout: what each value commands.
    pub fn fields(self) -> &'static [ActionField] {
        match self {
            Actuation::Impedance => &IMPEDANCE_ACTION,
            Actuation::Scfm => &SCFM_ACTION,
        }
    }

    /// Length of an action.
    pub fn dim(self) -> usize {
        self.fields().len()
    }
}

impl ActionField {
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            ActionField::Log10Krot(w) => ["log10_krot_r", "log10_krot_l"][w],
            ActionField::Psi0(w) => ["psi0_r", "psi0_l"][w],
            ActionField::Bias => "bias",
            ActionField::Omega => "omega",
            ActionField::Split(w) => ["split_r", "split_l"][w],
        }
    }

    /// The unit of the commanded value.
    pub fn unit(self) -> &'static str {
        match self {
            ActionField::Log10Krot(_) => "log10(N*m/rad)",
            ActionField::Psi0(_) | ActionField::Bias => "rad",
            ActionField::Omega => "rad/s",
            ActionField::Split(_) => "1",
        }
    }

    /// What it commands.
    pub fn doc(self) -> &'static str {
        match self {
            ActionField::Log10Krot(RIGHT) => "log10(k_rot) of the right wing",
            ActionField::Log10Krot(_) => "log10(k_rot) of the left wing",
            ActionField::Psi0(RIGHT) => "psi0 of the right wing",
            ActionField::Psi0(_) => "psi0 of the left wing",
            ActionField::Bias => "stroke bias beta_phi",
            ActionField::Omega => "stroke angular frequency, both wings",
            ActionField::Split(RIGHT) => "split-cycle fraction delta of the right wing",
            ActionField::Split(_) => "split-cycle fraction delta of the left wing",
        }
    }

    /// The commanded values that -1 and +1 map onto.
    pub fn bounds(self, p: &Params, flight: &FlightConfig) -> (f64, f64) {
        let (s, bias_max) = (&flight.scfm, flight.pitch.bias_max);
        match self {
            ActionField::Log10Krot(_) => (p.krot_min.log10(), p.krot_max.log10()),
            ActionField::Psi0(_) => (-p.psi0_max, p.psi0_max),
            ActionField::Bias => (-bias_max, bias_max),
            ActionField::Omega => (s.omega_min, s.omega_max),
            ActionField::Split(_) => (s.split_min, s.split_max),
        }
    }

    /// The commanded value that 0 maps onto: hover, for the vehicle trimmed at `k_op`.
    pub fn hover(self, p: &Params, k_op: f64) -> f64 {
        match self {
            ActionField::Log10Krot(_) => k_op.log10(),
            ActionField::Psi0(_) | ActionField::Bias => 0.0,
            ActionField::Omega => p.stroke_omega,
            ActionField::Split(_) => p.stroke_split,
        }
    }

    /// [`ActionField::bounds`] with [`ActionField::hover`] between them: low, hover, high.
    /// Fails, naming the field, if hover is not strictly inside (the map would fold).
    pub fn range(self, p: &Params, flight: &FlightConfig, k_op: f64) -> Result<(f64, f64, f64), Error> {
        let ((lo, hi), mid) = (self.bounds(p, flight), self.hover(p, k_op));
        if lo < mid && mid < hi {
            Ok((lo, mid, hi))
        } else {
            Err(Error::Invalid(format!(
                "action {}: its hover value {mid} is not inside its range ({lo}, {hi}) {}; widen the range",
                self.name(),
                self.unit()
            )))
        }
    }

    fn get(self, c: &CycleCommand) -> f64 {
        match self {
            ActionField::Log10Krot(w) => c.impedance[w].krot.log10(),
            ActionField::Psi0(w) => c.impedance[w].psi0,
            ActionField::Bias => c.bias,
            ActionField::Omega => c.omega,
            ActionField::Split(w) => c.split[w],
        }
    }

    fn set(self, c: &mut CycleCommand, v: f64) {
        match self {
            ActionField::Log10Krot(w) => c.impedance[w].krot = 10f64.powf(v),
            ActionField::Psi0(w) => c.impedance[w].psi0 = v,
            ActionField::Bias => c.bias = v,
            ActionField::Omega => c.omega = v,
            ActionField::Split(w) => c.split[w] = v,
        }
    }
}

/// Maps x in [-1, 1] onto [lo, hi], 0 onto mid.
fn scale(x: f64, (lo, mid, hi): (f64, f64, f64)) -> f64 {
    if x < 0.0 {
        mid + x * (mid - lo)
    } else {
        mid + x * (hi - mid)
    }
}

/// Maps y in [lo, hi] onto [-1, 1], mid onto 0 (the inverse of [`scale`]).
fn unscale(y: f64, (lo, mid, hi): (f64, f64, f64)) -> f64 {
    if y < mid {
        (y - mid) / (mid - lo)
    } else {
        (y - mid) / (hi - mid)
    }
}

/// Checks that every value of the action `a` is finite and within [-1, 1], naming the first
/// that is not by its index.
pub(crate) fn check_action(a: &[f32]) -> Result<(), Error> {
    for (j, &x) in a.iter().enumerate() {
        let x = f64::from(x);
        // The message is formatted only for a value at fault (NaN fails `contains`).
        if !(-1.0..=1.0).contains(&x) {
            check_field(&j.to_string(), x, Range::Closed(-1.0, 1.0), "1")?;
        }
    }
    Ok(())
}

/// The cycle command that the action `a` means (checked: finite, within [-1, 1]). What the
/// actuation does not command stays at hover: the nominal stroke (impedance), or k_op and
/// psi0 = 0 (SCFM).
pub(crate) fn command_of(
    p: &Params,
    flight: &FlightConfig,
    actuation: Actuation,
    k_op: f64,
    a: &[f32],
) -> Result<CycleCommand, Error> {
    check_action(a)?;
    let hover = ImpedanceCommand { krot: k_op, psi0: 0.0 };
    let mut cmd = CycleCommand { omega: p.stroke_omega, split: [p.stroke_split; 2], impedance: [hover; 2], bias: 0.0 };
    for (field, &x) in actuation.fields().iter().zip(a) {
        field.set(&mut cmd, scale(f64::from(x), field.range(p, flight, k_op)?));
    }
    Ok(cmd)
}

/// The normalised action that gives `cmd` (the inverse of [`command_of`]), clipped to [-1, 1].
pub(crate) fn action_of(
    p: &Params,
    flight: &FlightConfig,
    actuation: Actuation,
    k_op: f64,
    cmd: &CycleCommand,
    a: &mut [f32],
) -> Result<(), Error> {
    for (field, out) in actuation.fields().iter().zip(a) {
        *out = unscale(field.get(cmd), field.range(p, flight, k_op)?).clamp(-1.0, 1.0) as f32;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_observation_spans_tile_the_observation() {
        assert!(crate::fields::tiles(&OBS_FIELDS, OBS_DIM));
        assert_eq!(obs::PREVIEW.len, 3 * EnvConfig::default().preview_s.len());
    }

    #[test]
    fn an_observation_beyond_f32_saturates_instead_of_becoming_infinite() {
        // Found by tests/properties.rs: init_position_m = 1e300 gave an infinite observation.
        let p = Params::default();
        let k_op = crate::trim::trim(&p).unwrap().k_op;
        let mut s = VehicleState::hovering(&p, k_op).unwrap();
        s.position = Vector3::new(1e300, -1e60, 0.5);
        let m = Maneuver::builtin("hover").unwrap();
        let mut out = [0f32; OBS_DIM];
        observe(&EnvConfig::default(), k_op, &s, &m, None, &mut out);
        assert_eq!(out[obs::POSITION_ERROR.indices()], [f32::MAX, -f32::MAX, 0.5]);
        assert!(out.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn the_zero_action_is_the_hover_command() {
        let (p, f) = (Params::default(), FlightConfig::default());
        let k_op = crate::trim::trim(&p).unwrap().k_op;
        let imp = command_of(&p, &f, Actuation::Impedance, k_op, &[0.0; 5]).unwrap();
        assert_eq!(imp, CycleCommand::symmetric(k_op, 0.0, p.stroke_omega, p.stroke_split, 0.0));
        let scfm = command_of(&p, &f, Actuation::Scfm, k_op, &[0.0; 4]).unwrap();
        assert_eq!(scfm, imp);
        let mut a = [1.0f32; 5];
        action_of(&p, &f, Actuation::Impedance, k_op, &imp, &mut a).unwrap();
        assert_eq!(a, [0.0; 5]);
        // A hover value outside its range is refused, with the field's name.
        let narrow =
            FlightConfig { scfm: crate::control::ScfmGains { omega_max: 0.5 * p.stroke_omega, ..f.scfm }, ..f };
        let err = command_of(&p, &narrow, Actuation::Scfm, k_op, &[0.0; 4]).unwrap_err().to_string();
        assert!(err.contains("action omega") && err.contains("not inside its range"), "{err}");
    }

    #[test]
    fn actions_map_onto_the_control_ranges_and_back() {
        let (p, f) = (Params::default(), FlightConfig::default());
        let c = command_of(&p, &f, Actuation::Impedance, 4e-3, &[-1.0, 1.0, -1.0, 1.0, 0.0]).unwrap();
        assert!((c.impedance[0].krot - p.krot_min).abs() < 1e-12 && (c.impedance[1].krot - p.krot_max).abs() < 1e-12);
        assert!((c.impedance[0].psi0 + p.psi0_max).abs() < 1e-12 && c.bias == 0.0);
        let mut a = [0.0f32; 5];
        action_of(&p, &f, Actuation::Impedance, 4e-3, &c, &mut a).unwrap();
        assert!(a.iter().zip([-1.0, 1.0, -1.0, 1.0, 0.0]).all(|(x, y)| (x - y).abs() < 1e-6));
        // Half way on either side of 0 is half way to the bound, in log10(k_rot).
        let half = command_of(&p, &f, Actuation::Impedance, 4e-3, &[-0.5, 0.5, 0.0, 0.0, 0.0]).unwrap();
        let mid = |bound: f64| 10f64.powf(0.5 * (bound.log10() + 4e-3f64.log10()));
        assert!((half.impedance[0].krot / mid(p.krot_min) - 1.0).abs() < 1e-12);
        assert!((half.impedance[1].krot / mid(p.krot_max) - 1.0).abs() < 1e-12);
        let s = command_of(&p, &f, Actuation::Scfm, 4e-3, &[1.0, -1.0, 1.0, 0.0]).unwrap();
        assert_eq!(
            (s.omega, s.split, s.impedance[0].krot),
            (f.scfm.omega_max, [f.scfm.split_min, f.scfm.split_max], 4e-3)
        );
        let err = command_of(&p, &f, Actuation::Impedance, 4e-3, &[0.0, 1.5, 0.0, 0.0, 0.0]).unwrap_err().to_string();
        assert!(err.contains("1 = 1.5") && err.contains("[-1, 1]"), "{err}");
        assert!(command_of(&p, &f, Actuation::Impedance, 4e-3, &[f32::NAN, 0.0, 0.0, 0.0, 0.0]).is_err());
    }
}
