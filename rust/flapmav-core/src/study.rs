//! The setups of the two studies that drive [`crate::response`] (thesis §5.3): the
//! multisine identification of the wing around hover ([`SysidSetup`], `flapmav sysid`) and
//! the decoupling study over a grid of sine frequencies ([`CouplingSetup`], `flapmav
//! coupling`). Each is a field table: every setting's meaning, unit, default and allowed
//! range is written once here, and Python's `flapmav_env.study.sysid.SysidSetup` and
//! `flapmav_env.study.coupling.CouplingSetup` are these structs, with the study's own
//! methods added.
//!
//! Only the settings live here. The studies themselves (the multisine design, the
//! estimates, the correlations) are Python's: through `_core.cycle_response`, they run
//! [`crate::response::cycle_response`] (or [`crate::response::moving_response`]) with sines
//! that they build from these settings.
//! The module sits above [`crate::response`] (its limits bound the studies') and nothing in
//! the crate uses it.
//!
//! A setting's limit says where it comes from: the thesis's (the amplitudes of §5.3), what
//! the study's method needs, or the crate's rule that no accepted value makes a call run
//! for hours (every whole number is bounded above, and so is the product of the settings
//! that multiply a study's work).

use crate::error::{Error, Range};
use crate::fields::{field_table, FieldInfo, Table};
use crate::response::MAX_CYCLES;

field_table! {
    /// The multisine identification of the impedance-controlled wing around hover (thesis
    /// §5.3.1, Figs. 5.7-5.9): both commands moved at once by periodic multisines on
    /// interleaved lines, `periods` whole periods recorded after `settle_cycles`, once with the
    /// impedance filter (MODEL.md §2.4) in the loop and once bypassed.
    ///
    /// Besides each field's range, [`Table::validate`] checks that `f_min_hz < f_max_hz` and
    /// that `periods * period_cycles` is at most [`MAX_CYCLES`]. The design also needs
    /// `f_max_hz` below half the stroke frequency, which depends on the model's
    /// parameters; Python's `design` checks that.
    pub struct SysidSetup, table SYSID_FIELDS;
    /// Peak of the δK = log10(k_rot / k_op) multisine. Below 0.05, the thesis's limit on
    /// |δK| in its identification (§5.3.1); the design scales the multisine's finely sampled
    /// peak to 98 % of it.
    delta_k_amplitude: f64 = 0.04, "1", Range::Open(0.0, 0.05);
    /// Peak of the ψ0 multisine. Below 0.1 rad, the thesis's limit on |ψ0| in its
    /// identification (§5.3.1).
    psi0_amplitude: f64 = 0.08, "rad", Range::Open(0.0, 0.1);
    /// Lowest excited line. Above 0 and below `f_max_hz`.
    f_min_hz: f64 = 0.1, "Hz", Range::Positive;
    /// Highest excited line. Above `f_min_hz`; the design needs it below half the stroke
    /// frequency (12.5 Hz at the nominal stroke), the Nyquist frequency of once-a-cycle
    /// averages.
    f_max_hz: f64 = 12.0, "Hz", Range::Positive;
    /// Stroke cycles per period of the multisine (1000 at 25 Hz: 40 s, lines every
    /// 0.025 Hz). At least 64: the study's floor, a period of 2.56 s at 25 Hz that still
    /// holds a few lines of each input below the Nyquist frequency. At most 10 000 (400 s,
    /// lines every 0.0025 Hz), which bounds the design's finely sampled multisine (64 samples
    /// a cycle, for each line: 64 million values at the bounds of this and `lines`).
    period_cycles: u32 = 1000, "1", Range::Whole(64, 10_000);
    /// Periods recorded and averaged. At least 2: the estimates average over periods, and
    /// with one period the coherence is 1 whatever the data. At most 1000; the product
    /// `periods * period_cycles` is bounded too, by the most cycles one response records
    /// (100 000, `response::MAX_CYCLES`).
    periods: u32 = 4, "1", Range::Whole(2, 1000);
    /// Excited lines per input, log-spaced from `f_min_hz` to `f_max_hz`. At least 2, what
    /// the first-order fit with a rate term needs; at most 100 (the design's cost grows with
    /// it). Fewer are excited when the period holds fewer distinct lines.
    lines: u32 = 24, "1", Range::Whole(2, 100);
    /// Cycles flown with the excitation on before the first recorded one, so that the pitch
    /// transient (2 J_ψ / b_ψ ≈ 6 ms, MODEL.md §2.5) and the filter's (16 ms, §2.4) have died
    /// out: 50 cycles are 2 s at 25 Hz. At most 10 000 (400 s).
    settle_cycles: u32 = 50, "1", Range::Whole(0, 10_000);
    /// The seed of the multisines' random phases (numpy's `default_rng`). Any 32-bit
    /// whole number; it does not change the work.
    seed: u32 = 0, "1", Range::Whole(0, u32::MAX);
}

impl Table for SysidSetup {
    const FIELDS: &'static [FieldInfo] = SYSID_FIELDS;
    const NOUN: &'static str = "sysid setting";

    fn validate(&self) -> Result<(), Error> {
        self.check_fields()?;
        check_band(self.f_min_hz, self.f_max_hz)?;
        let recorded = u64::from(self.periods) * u64::from(self.period_cycles);
        if recorded > u64::from(MAX_CYCLES) {
            return Err(Error::Invalid(format!(
                "periods * period_cycles = {} * {} = {recorded} recorded cycles is outside the allowed range \
                 [128, {MAX_CYCLES}] (the most cycles one response records)",
                self.periods, self.period_cycles
            )));
        }
        Ok(())
    }
}

/// The most recorded run time of a decoupling study, n² · `duration_s` (s): the cost of the
/// largest grid (200 points a side) at the default 2 s a run, about 2 · 200² runs of
/// 60 cycles at the nominal stroke. That is under ten minutes: n = 40 took 20 s on the two
/// shared cores it was measured on, and the work grows with n². Without this bound, n = 200
/// at 60 s a run would take hours.
pub const MAX_COUPLING_RUN_S: f64 = 80_000.0;

field_table! {
    /// The decoupling study of the impedance-controlled wing around hover (thesis §5.3.2,
    /// Fig. 5.10): over an `n` by `n` grid of frequencies f_K and f_Ψ from `f_min_hz` to
    /// `f_max_hz`, δK alone, ψ0 alone and both at once, each as one sine through the
    /// impedance filter (MODEL.md §2.4), for `duration_s` a run; a grid point is decoupled
    /// when the overall force correlates with the ideal one by at least `ideal_min` and with
    /// the disturbance by at most `disturbance_max` in magnitude.
    ///
    /// Besides each field's range, [`Table::validate`] checks that `f_min_hz < f_max_hz` and
    /// that n² · `duration_s` is at most [`MAX_COUPLING_RUN_S`].
    pub struct CouplingSetup, table COUPLING_FIELDS;
    /// Amplitude of the δK = log10(k_rot / k_op) sine. At most 0.05, the thesis's amplitude
    /// in its study (§5.3.2).
    delta_k_amplitude: f64 = 0.05, "1", Range::OpenClosed(0.0, 0.05);
    /// Amplitude of the ψ0 sine. At most 0.1 rad, the thesis's amplitude in its study
    /// (§5.3.2).
    psi0_amplitude: f64 = 0.1, "rad", Range::OpenClosed(0.0, 0.1);
    /// Lowest grid frequency. Above 0 (a sine at 0 Hz is a constant command, whose forces
    /// have no variance to correlate) and below `f_max_hz`.
    f_min_hz: f64 = 1.0, "Hz", Range::Positive;
    /// Highest grid frequency. Above `f_min_hz`; above 12.5 Hz, once-a-cycle averages alias.
    f_max_hz: f64 = 20.0, "Hz", Range::Positive;
    /// Grid points in each frequency, `f_min_hz` to `f_max_hz`. At least 2; at most 200
    /// (n² + 2n runs for each averaging).
    n: u32 = 20, "1", Range::Whole(2, 200);
    /// Recorded time of each run, after the settling cycles. At most 60 s; n² · `duration_s`
    /// is bounded too, by 80 000 s (`study::MAX_COUPLING_RUN_S`: 200 points a side at 2 s a
    /// run), so that no grid runs for hours.
    duration_s: f64 = 2.0, "s", Range::OpenClosed(0.0, 60.0);
    /// Decoupled: the correlation of the overall force with the ideal one is at least this,
    /// for lift and thrust. The study's choice (the thesis gives its surfaces, not numbers);
    /// a correlation is at most 1.
    ideal_min: f64 = 0.9, "1", Range::OpenClosed(0.0, 1.0);
    /// Decoupled: the correlation of the overall force with the disturbance is at most this
    /// in magnitude, for lift and thrust. The study's choice; below 1, which every
    /// correlation would meet.
    disturbance_max: f64 = 0.3, "1", Range::ClosedOpen(0.0, 1.0);
}

impl Table for CouplingSetup {
    const FIELDS: &'static [FieldInfo] = COUPLING_FIELDS;
    const NOUN: &'static str = "coupling setting";

    fn validate(&self) -> Result<(), Error> {
        self.check_fields()?;
        check_band(self.f_min_hz, self.f_max_hz)?;
        let run_s = f64::from(self.n).powi(2) * self.duration_s;
        if run_s > MAX_COUPLING_RUN_S {
            return Err(Error::Invalid(format!(
                "n^2 * duration_s = {}^2 * {:?} s = {run_s:?} s of recorded runs is outside the allowed range \
                 (0, {MAX_COUPLING_RUN_S}] s (200 points a side at 2 s a run)",
                self.n, self.duration_s
            )));
        }
        Ok(())
    }
}

/// `f_min_hz < f_max_hz`, named with both values.
fn check_band(f_min_hz: f64, f_max_hz: f64) -> Result<(), Error> {
    if f_min_hz < f_max_hz {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "f_min_hz = {f_min_hz:?} Hz is outside the allowed range (0, f_max_hz = {f_max_hz:?}) Hz"
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Setting;

    fn set(key: &str, value: serde_json::Value) -> Vec<(String, Setting)> {
        vec![(key.to_owned(), Setting::Json(value))]
    }

    fn whole(value: f64) -> serde_json::Value {
        serde_json::json!(value as i64)
    }

    /// Every field of a table: a value just outside each bound is refused by name, with
    /// the value and the range; a value at an included bound is accepted.
    fn every_range_is_enforced<T: Table + std::fmt::Debug>() {
        let base = T::default();
        base.validate().unwrap();
        for f in T::FIELDS {
            assert!(!f.doc.is_empty() && !f.unit.is_empty(), "{}", f.name);
            let (is_whole, cases): (bool, Vec<(f64, bool)>) = match f.range {
                Range::Positive => (false, vec![(0.0, false), (-1e-9, false), (1e-6, true)]),
                Range::Open(lo, hi) => (false, vec![(lo, false), (hi, false), (hi * (1.0 - 1e-9), true)]),
                Range::OpenClosed(lo, hi) => (false, vec![(lo, false), (hi, true), (hi * (1.0 + 1e-9), false)]),
                Range::ClosedOpen(lo, hi) => (false, vec![(lo, true), (lo - 1e-9, false), (hi, false)]),
                Range::Whole(lo, hi) => {
                    let (lo, hi) = (f64::from(lo), f64::from(hi));
                    (true, vec![(lo, true), (hi, true), (lo - 1.0, false), (hi + 1.0, false)])
                }
                r => panic!("{}: no cases for {r}", f.name),
            };
            for (x, ok) in cases {
                let value = if is_whole { whole(x) } else { serde_json::json!(x) };
                // A bound alone may break a rule between fields (f_min_hz at f_max_hz): keep
                // the others where that rule holds.
                let mut overrides = set(f.name, value);
                if ok && f.name == "f_max_hz" {
                    overrides.push(("f_min_hz".into(), Setting::Json(serde_json::json!(1e-7))));
                }
                if ok && f.name == "n" {
                    overrides.push(("duration_s".into(), Setting::Json(serde_json::json!(1.0))));
                }
                if ok && f.name == "periods" {
                    overrides.push(("period_cycles".into(), Setting::Json(serde_json::json!(64))));
                }
                if ok && f.name == "period_cycles" {
                    overrides.push(("periods".into(), Setting::Json(serde_json::json!(2))));
                }
                match base.with_overrides(overrides) {
                    Ok(_) => assert!(ok, "{} = {x} was accepted", f.name),
                    Err(e) => {
                        assert!(!ok, "{} = {x} was refused: {e}", f.name);
                        let e = e.to_string();
                        assert!(e.starts_with(&format!("{} = ", f.name)), "{e}");
                        assert!(e.contains(&f.range.to_string()) && e.contains("allowed range"), "{e}");
                    }
                }
            }
            let e = base.with_overrides([(f.name.to_owned(), Setting::NotFinite(f64::NAN))]).unwrap_err();
            assert!(e.to_string().starts_with(&format!("{} = NaN", f.name)), "{e}");
        }
    }

    #[test]
    fn sysid_ranges_are_enforced() {
        every_range_is_enforced::<SysidSetup>();
    }

    #[test]
    fn coupling_ranges_are_enforced() {
        every_range_is_enforced::<CouplingSetup>();
    }

    #[test]
    fn the_band_is_checked_with_both_values() {
        let s = SysidSetup { f_min_hz: 5.0, f_max_hz: 2.0, ..SysidSetup::default() };
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "f_min_hz = 5.0 Hz is outside the allowed range (0, f_max_hz = 2.0) Hz"
        );
        let c = CouplingSetup { f_min_hz: 20.0, ..CouplingSetup::default() };
        assert!(c.validate().unwrap_err().to_string().starts_with("f_min_hz = 20.0 Hz is outside"));
        CouplingSetup { f_min_hz: 19.999, ..CouplingSetup::default() }.validate().unwrap();
    }

    #[test]
    fn the_work_of_a_study_is_bounded() {
        let s = SysidSetup { periods: 10, period_cycles: 10_000, ..SysidSetup::default() };
        s.validate().unwrap();
        let e = SysidSetup { periods: 11, ..s }.validate().unwrap_err().to_string();
        assert!(e.starts_with("periods * period_cycles = 11 * 10000 = 110000 recorded cycles is outside"), "{e}");
        let c = CouplingSetup { n: 200, duration_s: 2.0, ..CouplingSetup::default() };
        c.validate().unwrap();
        let e = CouplingSetup { duration_s: 2.5, ..c }.validate().unwrap_err().to_string();
        assert!(e.starts_with("n^2 * duration_s = 200^2 * 2.5 s = 100000.0 s"), "{e}");
        assert!(e.contains("(0, 80000] s"), "{e}");
    }

    #[test]
    fn unknown_settings_and_wrong_types_are_refused_by_name() {
        let e = SysidSetup::default().with_overrides(set("line", serde_json::json!(3))).unwrap_err().to_string();
        assert!(e.starts_with("unknown sysid setting \"line\"; the sysid settings are: delta_k_amplitude,"), "{e}");
        let e = CouplingSetup::default().with_overrides(set("n", serde_json::json!(2.5))).unwrap_err().to_string();
        assert!(e.starts_with("n = 2.5: ") && e.contains("whole numbers in [2, 200]"), "{e}");
        let e = SysidSetup::default().with_overrides(set("seed", serde_json::json!(-1))).unwrap_err().to_string();
        assert!(e.starts_with("seed = -1: ") && e.contains("whole numbers in [0, 4294967295]"), "{e}");
    }
}
