//! The one configuration of the model (MODEL.md §1, plus the stroke, filter and
//! numerics choices of §2).
//!
//! Every parameter is a field of [`Params`]. Its default, unit, meaning and allowed
//! range are written once, in the field table below, and everything else (the Python
//! `Params` class, the CLI, the docs) reads them from here.
//!
//! Units are SI and angles are radians, as inside all of the code. The fields keep the
//! model's own symbols (`rho`, `m_body`, `j_psi`), their units in the table; a field whose
//! unit is not SI radians says so in its name (`impedance_filter_hz`).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Range};
use crate::fields::{checked_by_serde, field_table, FieldInfo, Table};

/// How the air meets the wings (MODEL.md §3.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Airflow {
    /// The thesis's model: air moves over a wing only through its flapping, even in
    /// forward flight.
    #[default]
    Hover,
    /// Each wing sees the air relative to the moving, rotating body: v + Omega x p is
    /// added to the flapping velocity at the centre of pressure.
    Relative,
}

checked_by_serde!(Airflow);

field_table! {
    /// Every parameter of the model, with the defaults of MODEL.md §1.
    ///
    /// Load overrides with [`Table::from_path`] (TOML or JSON); unknown keys are
    /// an error. Call [`Table::validate`] before use; the constructors do.
    pub struct Params, table FIELDS;
    /// Air density (§1).
    rho: f64 = 1.28, "kg/m^3", Range::Positive;
    /// Gravitational acceleration (§1).
    g: f64 = 9.81, "m/s^2", Range::Positive;
    /// Wing span R_w (§1).
    wing_span: f64 = 0.08, "m", Range::Positive;
    /// Wing shape coefficient S1 of the translational force; holds the factor 1/2 (§1, §2.3).
    s1: f64 = 0.0442, "1", Range::Positive;
    /// Wing shape coefficient S2 of the rotational force; holds the factor 1/2 (§1, §2.3).
    s2: f64 = 0.0595, "1", Range::Positive;
    /// Spanwise distance r_CoP of the centre of pressure from the stroke axis, as a fraction of the span (§1).
    r_cop_per_span: f64 = 0.7221, "1 (of wing_span)", Range::Positive;
    /// Chordwise distance z_CoP of the centre of pressure from the pitch axis, as a fraction of the span (§1).
    z_cop_per_span: f64 = 0.0673, "1 (of wing_span)", Range::Positive;
    /// Moment of inertia J_psi of one wing about its pitch axis (§1).
    j_psi: f64 = 1.564e-8, "kg*m^2", Range::Positive;
    /// Passive pitch damping b_psi (§1, §2.4).
    b_psi: f64 = 5e-6, "N*m*s", Range::NonNegative;
    /// The spring's true stiffness over the commanded one (§2.4): the joint exerts
    /// k_rot_gain * k_rot. 1 in the thesis; a model error for robustness studies (a spring
    /// stiffer or softer than its actuator believes). Commands, the filters and the
    /// observations keep the commanded k_rot.
    k_rot_gain: f64 = 1.0, "1", Range::Positive;
    /// Moment of inertia J_phi of one wing about its stroke axis (§1, §4).
    j_phi: f64 = 4.894e-7, "kg*m^2", Range::NonNegative;
    /// Stroke damping b_phi (§1, §4).
    b_phi: f64 = 1e-5, "N*m*s", Range::NonNegative;
    /// Rotational-force coefficient c_rot (§2.3). The default 0.4*pi fits the thesis's
    /// hover figures best; thin-airfoil theory with the pitch axis at the quarter chord gives pi/2.
    c_rot: f64 = 0.4 * PI, "1", Range::NonNegative;
    /// Vehicle mass; the wings' mass is neglected (§1).
    m_body: f64 = 4e-3, "kg", Range::Positive;
    /// Body moment of inertia about x (§1, §3.3).
    j_roll: f64 = 4.38e-6, "kg*m^2", Range::Positive;
    /// Body moment of inertia about y (§1, §3.3).
    j_pitch: f64 = 4.38e-6, "kg*m^2", Range::Positive;
    /// Body moment of inertia about z (§1, §3.3).
    j_yaw: f64 = 1.15e-7, "kg*m^2", Range::Positive;
    /// Body rotational damping b_omega (§1, §3.3).
    b_omega: f64 = 3e-3, "N*m*s", Range::NonNegative;
    /// Body quadratic drag coefficient b_v (§1, §3.3).
    b_v: f64 = 4e-4, "N*s^2/m^2", Range::NonNegative;
    /// Height H0 of the centre of pressure above the centre of mass at psi = 0 (§1, §3.2).
    h0: f64 = 2.89e-2, "m", Range::Closed(-1.0, 1.0);
    /// Forward offset U0 of the stroke axes from the centre of mass (§1, §3.2).
    u0: f64 = 5.8e-3, "m", Range::Closed(-1.0, 1.0);
    /// Body width W_body at the wing roots (§1).
    w_body: f64 = 1.16e-2, "m", Range::NonNegative;
    /// Muscle-spring constant A^2 R^6 of the impedance actuator (§1, §4).
    a2r6: f64 = 2.5e-5, "N^2*m^2", Range::Positive;
    /// Nominal stroke amplitude A0 (§1, §2.1).
    stroke_amplitude: f64 = PI / 3.0, "rad", Range::Open(0.0, PI / 2.0);
    /// Nominal stroke angular frequency omega, 2*pi times the flapping frequency (§1, §2.1).
    stroke_omega: f64 = 50.0 * PI, "rad/s", Range::Positive;
    /// Nominal split-cycle fraction delta: the share of the period spent on the backstroke (§2.1).
    stroke_split: f64 = 0.5, "1", Range::Open(0.0, 1.0);
    /// Nominal stroke bias beta_phi (§2.1).
    stroke_bias: f64 = 0.0, "rad", Range::Open(-PI / 2.0, PI / 2.0);
    /// Lower end of the controllers' stiffness range (§2.4). A limit for controllers, not a validation bound.
    krot_min: f64 = 2e-3, "N*m/rad", Range::Positive;
    /// Upper end of the controllers' stiffness range (§2.4).
    krot_max: f64 = 2e-2, "N*m/rad", Range::Positive;
    /// Largest |psi0| the controllers may command (§2.4): 20 degrees.
    psi0_max: f64 = 20.0 * PI / 180.0, "rad", Range::Open(0.0, PI / 2.0);
    /// Cut-off of the first-order low-pass filter between an impedance command and the joint,
    /// on log10(k_rot) and on psi0 (§2.4).
    impedance_filter_hz: f64 = 10.0, "Hz", Range::Positive;
    /// RK4 substeps per stroke cycle (§2.5); stroke reversals fall on substep boundaries.
    /// The default is the smallest setting of `flapmav bench-throughput`'s accuracy table at
    /// which the stroke-averaged lift, thrust and stroke power are all within 1e-5 of a
    /// converged integration (docs/results/throughput.md).
    substeps_per_cycle: u32 = 70, "1", Range::Whole(8, 20_000);
    /// How the air meets the wings in flight (§3.4): "hover" (the thesis's model) or "relative".
    airflow: Airflow = Airflow::Hover, "1", Range::OneOf("\"hover\", \"relative\"");
    /// Cycles flown from rest before a stroke average is taken, so that the motion is
    /// periodic (§2.5); the pitch transient decays with 2 J_psi / b_psi, about 6 ms.
    warmup_cycles: u32 = 5, "1", Range::Whole(0, 1000);
}

impl Table for Params {
    const FIELDS: &'static [FieldInfo] = FIELDS;
    const NOUN: &'static str = "parameter";

    fn validate(&self) -> Result<(), Error> {
        self.check_fields()?;
        if self.krot_min >= self.krot_max {
            return Err(Error::Invalid(format!(
                "krot_min = {} must be below krot_max = {}",
                self.krot_min, self.krot_max
            )));
        }
        Ok(())
    }
}

impl Params {
    /// The body weight m_body * g (N): the unit "bw" of forces in tables and plots.
    #[allow(non_snake_case)]
    pub fn weight_N(&self) -> f64 {
        self.m_body * self.g
    }

    /// r_CoP (m), the spanwise distance of the centre of pressure (§1).
    pub fn r_cop(&self) -> f64 {
        self.r_cop_per_span * self.wing_span
    }

    /// z_CoP (m), the chordwise distance of the centre of pressure (§1).
    pub fn z_cop(&self) -> f64 {
        self.z_cop_per_span * self.wing_span
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_every_field_is_documented() {
        Params::default().validate().unwrap();
        for f in FIELDS {
            assert!(!f.doc.is_empty() && !f.unit.is_empty(), "{}", f.name);
        }
    }

    #[test]
    fn toml_overrides_and_rejects_unknown_keys() {
        let p = Params::from_toml_str("rho = 1.2\nsubsteps_per_cycle = 200").unwrap();
        assert_eq!(p.rho, 1.2);
        assert_eq!(p.substeps_per_cycle, 200);
        assert_eq!(p.g, 9.81);
        let e = Params::from_toml_str("rhoo = 1.2").unwrap_err().to_string();
        assert!(e.contains("rhoo"), "{e}");
    }

    #[test]
    fn a_value_of_the_wrong_type_is_refused_by_name() {
        // Found by tests/properties.rs: serde's message named no key ("invalid value: integer
        // `4294967296`, expected u32").
        for (text, key) in [
            ("substeps_per_cycle = 4294967296", "substeps_per_cycle"),
            ("rho = 1.2\nwarmup_cycles = -1", "warmup_cycles"),
            ("airflow = 3", "airflow"),
            ("rho = \"x\"", "rho"),
        ] {
            let e = Params::from_toml_str(text).unwrap_err().to_string();
            assert!(e.starts_with(&format!("config: {key}: ")) && !e.contains('\n'), "{e}");
        }
        let e = Params::from_json_str(r#"{"rho": 1.2, "substeps_per_cycle": 7.5}"#).unwrap_err().to_string();
        assert!(e.starts_with("config: substeps_per_cycle: "), "{e}");
        // Unknown keys and syntax errors keep serde's message (it names the key, or a place).
        assert!(!Params::from_toml_str("rhoo = 1").unwrap_err().to_string().contains("rhoo: "));
        assert!(Params::from_json_str("{").is_err());
        let e = crate::control::FlightConfig::from_toml_str(
            &crate::control::DEFAULT_FLIGHT_TOML.replace("kp = 10.0", "kp = \"fast\""),
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("config: pitch.kp: "), "{e}");
    }

    #[test]
    fn a_string_with_a_newline_is_echoed_on_one_line() {
        // Found by the Python property tests (tests/property/test_config.py): serde echoed
        // airflow = "a\nb" raw, and the message spanned two lines.
        let set = |v: &str| [("airflow".to_owned(), crate::Setting::Json(serde_json::json!(v)))];
        let e = Params::default().with_overrides(set("a\nb")).unwrap_err().to_string();
        assert!(e.starts_with("airflow = \"a\\nb\": unknown variant `a\\nb`") && !e.contains('\n'), "{e}");
        let e = Params::from_toml_str("airflow = \"x\\r\\ny\"").unwrap_err().to_string();
        assert!(e.contains("airflow") && !e.contains('\n') && !e.contains('\r'), "{e}");
    }

    #[test]
    fn json_round_trips() {
        let p = Params { c_rot: PI / 2.0, ..Params::default() };
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(Params::from_json_str(&text).unwrap(), p);
    }

    #[test]
    fn out_of_range_names_field_value_and_range() {
        let p = Params { stroke_split: 1.5, ..Params::default() };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("stroke_split") && e.contains("1.5") && e.contains("(0, 1)"), "{e}");
        let p = Params { rho: f64::NAN, ..Params::default() };
        assert!(p.validate().unwrap_err().to_string().contains("rho = NaN"));
    }
}
