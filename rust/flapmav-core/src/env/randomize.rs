//! Randomised vehicles (domain randomisation): each episode of each sub-environment flies its
//! own draw of the model around the batch's [`Params`], set by the `randomize` setting.
//!
//! A spread s of a parameter draws it uniformly in [(1 - s) x, (1 + s) x] about the batch's
//! value x, at every reset, from the sub-environment's own generator: the draws are per
//! vehicle, seeded by the reset's seed, and do not depend on the threads or the neighbours.
//! The controllers and the action scaling keep the nominal model (its trim k_op, its hover
//! power): they do not know the vehicle they fly, as a real vehicle's would not.

use std::collections::BTreeMap;

use rand::rngs::StdRng;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check_field, Error, Range};
use crate::fields::{Checked, FieldInfo, Table};
use crate::params::Params;

/// The parameters an environment may randomise: the vehicle's physics (§1, §2.4, §3). Not the
/// controllers' limits (`krot_min`, `krot_max`, `psi0_max`), the nominal stroke that the
/// commands set (`stroke_omega`, `stroke_split`, `stroke_bias`), gravity, the numerics, the
/// airflow, or `w_body` (which no equation of motion reads).
pub const RANDOMIZABLE: [&str; 23] = [
    "rho",
    "wing_span",
    "s1",
    "s2",
    "r_cop_per_span",
    "z_cop_per_span",
    "j_psi",
    "b_psi",
    "k_rot_gain",
    "j_phi",
    "b_phi",
    "c_rot",
    "m_body",
    "j_roll",
    "j_pitch",
    "j_yaw",
    "b_omega",
    "b_v",
    "h0",
    "u0",
    "a2r6",
    "stroke_amplitude",
    "impedance_filter_hz",
];

/// The range of a spread: below 1, so that every draw keeps the parameter's sign.
const SPREAD: Range = Range::ClosedOpen(0.0, 1.0);

/// How one parameter varies: its factor on the batch's value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Spread {
    /// A relative spread s: the factor is uniform in [1 - s, 1 + s].
    Relative(f64),
    /// The factor is uniform in [lo, hi]; equal ends fix it.
    Factors([f64; 2]),
}

impl Spread {
    /// The ends of the factor's range.
    fn ends(self) -> [f64; 2] {
        match self {
            Spread::Relative(s) => [1.0 - s, 1.0 + s],
            Spread::Factors(ends) => ends,
        }
    }

    /// A draw of the factor (nothing is drawn when the ends are equal).
    fn draw(self, rng: &mut StdRng) -> f64 {
        let [lo, hi] = self.ends();
        if lo < hi {
            rng.gen_range(lo..=hi)
        } else {
            lo
        }
    }
}

/// The `randomize` setting: {name: spread or [lo, hi]}. Empty by default: every episode flies
/// the batch's own model.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Spreads(pub BTreeMap<String, Spread>);

impl Checked for Spreads {
    fn check(&self, field: &FieldInfo) -> Result<(), Error> {
        for (name, &spread) in &self.0 {
            if !RANDOMIZABLE.contains(&name.as_str()) {
                return Err(Error::Invalid(format!("{} names {name:?}, which is not {}", field.name, field.range)));
            }
            let key = format!("{}.{name}", field.name);
            match spread {
                Spread::Relative(s) => check_field(&key, s, SPREAD, "1")?,
                Spread::Factors([lo, hi]) => {
                    check_field(&format!("{key}[0]"), lo, Range::Positive, "1")?;
                    check_field(&format!("{key}[1]"), hi, Range::Positive, "1")?;
                    if lo > hi {
                        return Err(Error::Invalid(format!(
                            "{key} = [{lo}, {hi}]: the low factor is above the high one"
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}

impl Spreads {
    /// Whether every parameter keeps the batch's value.
    pub fn is_empty(&self) -> bool {
        self.0.values().all(|s| s.ends() == [1.0, 1.0])
    }

    /// Checks that both ends of every spread give a valid model of `nominal`, so that no draw
    /// can fail at a reset; the error names the setting, the value it reaches and the range.
    pub fn check_ends(&self, nominal: &Params) -> Result<(), Error> {
        for (name, &spread) in &self.0 {
            for factor in spread.ends() {
                let p = scaled(nominal, &[(name.as_str(), factor)])?;
                let shown = serde_json::to_string(&spread).unwrap_or_default();
                p.validate().map_err(|e| Error::Invalid(format!("randomize.{name} = {shown} reaches {e}")))?;
            }
        }
        Ok(())
    }

    /// A draw of the model about `nominal`, from `rng`, in name order (none when every
    /// parameter keeps its value, which draws nothing).
    pub fn draw(&self, nominal: &Params, rng: &mut StdRng) -> Option<Params> {
        if self.is_empty() {
            return None;
        }
        let factors: Vec<(&str, f64)> = self.0.iter().map(|(name, s)| (name.as_str(), s.draw(rng))).collect();
        Some(scaled(nominal, &factors).expect("the names were checked"))
    }
}

/// `p` with each named parameter times its factor.
fn scaled(p: &Params, factors: &[(&str, f64)]) -> Result<Params, Error> {
    let mut map = p.to_map();
    for &(name, factor) in factors {
        let x = map
            .get(name)
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| Error::Invalid(format!("no parameter {name:?}")))?;
        map.insert(name.to_owned(), serde_json::json!(x * factor));
    }
    serde_json::from_value(serde_json::Value::Object(map)).map_err(|e| Error::Invalid(e.to_string()))
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn spreads(pairs: &[(&str, f64)]) -> Spreads {
        Spreads(pairs.iter().map(|&(k, v)| (k.to_owned(), Spread::Relative(v))).collect())
    }

    #[test]
    fn every_randomizable_name_is_a_number_of_the_model() {
        let map = Params::default().to_map();
        for name in RANDOMIZABLE {
            assert!(map.get(name).is_some_and(serde_json::Value::is_f64), "{name}");
        }
    }

    #[test]
    fn a_draw_scales_each_named_parameter_within_its_spread_and_no_other() {
        let nominal = Params::default();
        let s = spreads(&[("m_body", 0.2), ("k_rot_gain", 0.1)]);
        let mut rng = StdRng::seed_from_u64(7);
        for _ in 0..200 {
            let p = s.draw(&nominal, &mut rng).unwrap();
            assert!((p.m_body / nominal.m_body - 1.0).abs() <= 0.2 + 1e-12);
            assert!((p.k_rot_gain - 1.0).abs() <= 0.1 + 1e-12);
            assert_eq!(Params { m_body: nominal.m_body, k_rot_gain: 1.0, ..p }, nominal);
        }
        assert_eq!(spreads(&[("m_body", 0.0)]).draw(&nominal, &mut rng), None, "a zero spread is the nominal model");
        let fixed = Spreads([("m_body".to_owned(), Spread::Factors([1.2, 1.2]))].into());
        let p = fixed.draw(&nominal, &mut rng).unwrap();
        assert_eq!(p, Params { m_body: nominal.m_body * 1.2, ..nominal.clone() }, "equal ends: a fixed error");
        let text = r#"{"m_body": 0.1, "b_psi": [0.5, 2.0]}"#;
        let parsed: Spreads = serde_json::from_str(text).unwrap();
        assert_eq!(parsed.0["m_body"], Spread::Relative(0.1));
        assert_eq!(parsed.0["b_psi"], Spread::Factors([0.5, 2.0]));
    }

    #[test]
    fn bad_spreads_are_named() {
        let field = FieldInfo { name: "randomize", unit: "1", doc: "", range: Range::Names(&RANDOMIZABLE) };
        let e = spreads(&[("m_body", 1.5)]).check(&field).unwrap_err().to_string();
        assert!(e.starts_with("randomize.m_body = 1.5 is outside the allowed range [0, 1)"), "{e}");
        let e = spreads(&[("g", 0.1)]).check(&field).unwrap_err().to_string();
        assert!(e.starts_with("randomize names \"g\", which is not one of \"rho\""), "{e}");
        let e = spreads(&[("stroke_amplitude", 0.6)]).check_ends(&Params::default()).unwrap_err().to_string();
        assert!(e.starts_with("randomize.stroke_amplitude = 0.6 reaches stroke_amplitude = 1.67"), "{e}");
        spreads(&[("stroke_amplitude", 0.4)]).check_ends(&Params::default()).unwrap();
        let e = Spreads([("m_body".to_owned(), Spread::Factors([1.3, 1.2]))].into()).check(&field).unwrap_err();
        assert_eq!(e.to_string(), "randomize.m_body = [1.3, 1.2]: the low factor is above the high one");
        let e = Spreads([("m_body".to_owned(), Spread::Factors([0.0, 1.2]))].into()).check(&field).unwrap_err();
        assert!(e.to_string().starts_with("randomize.m_body[0] = 0.0 is outside the allowed range"), "{e}");
    }
}
