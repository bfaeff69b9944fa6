//! Property tests of every entry point of the core that user input reaches (issue 16,
//! "Reliability, measured"): the parameter tables (`Params`, `EnvConfig`) and the flight
//! config, field by field; config documents in TOML and JSON; waypoint paths and files;
//! `stroke_average` and `trim`; the batched environment's reset and step.
//!
//! The property everywhere: the call returns `Err` whose one-line message names the field at
//! fault, or `Ok` with finite outputs. It never panics (each call runs under
//! `catch_unwind`), never returns a NaN, and never hangs (work is kept small: where a valid
//! setting would make a case expensive, e.g. `substeps_per_cycle` = 4e9, the case checks the
//! validation only).
//!
//! The fields come from the tables the crate exposes (`FIELDS`, `ENV_FIELDS`, and the flight
//! config's own serialisation), so a new field is covered without editing this file.
//!
//! Cases per property: [`CASES`] by default; the standard `PROPTEST_CASES` variable
//! overrides it.

use std::panic::{catch_unwind, AssertUnwindSafe};

use flapmav_core::control::FlightConfig;
use flapmav_core::env::{Autoreset, BatchEnv, EnvConfig, StepInfo, StepOut, ENV_FIELDS, OBS_DIM};
use flapmav_core::maneuver::{Maneuver, Waypoint};
use flapmav_core::{stroke_average, trim, Error, ImpedanceCommand, Params, Stroke, Table, WingCommand, FIELDS};
use proptest::prelude::*;
use proptest::test_runner::Config;

/// Cases per property unless `PROPTEST_CASES` says otherwise.
const CASES: u32 = 256;

fn config(default_cases: u32) -> Config {
    // `Config::default()` reads PROPTEST_CASES; only a run that did not set it gets ours.
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default_cases);
    Config { cases, failure_persistence: None, ..Config::default() }
}

/// Runs `f`, turning a panic into a failed property (with its message).
fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> Result<T, TestCaseError> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|e| {
        let msg = e
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| (*s).to_owned()))
            .unwrap_or_default();
        TestCaseError::fail(format!("{what} panicked: {msg}"))
    })
}

/// The floats that break code: NaN, the infinities, subnormals, the extremes, zero and its
/// sign, small negatives, and anything at all.
fn nasty_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(f64::MIN_POSITIVE / 4.0),
        Just(-f64::MIN_POSITIVE / 4.0),
        Just(5e-324),
        Just(f64::MAX),
        Just(-f64::MAX),
        Just(1e300),
        Just(-1e300),
        Just(1e-300),
        Just(1e9),
        Just(1e20),
        Just(3.5e38),
        Just(0.0),
        Just(-0.0),
        Just(-1.0),
        Just(1.0),
        -10.0..10.0f64,
        any::<f64>(),
    ]
}

/// Integers for whole-number fields: zero, small, the u32 edges, past them, negatives.
fn nasty_int() -> impl Strategy<Value = i64> {
    prop_oneof![
        Just(0i64),
        Just(1),
        Just(7),
        Just(8),
        Just(-1),
        Just(i64::from(u32::MAX)),
        Just(i64::from(u32::MAX) + 1),
        Just(i64::MAX),
        Just(i64::MIN),
        0..300i64,
    ]
}

/// A TOML value of the same shape as `default` with the number(s) replaced: a float for a
/// float, an integer (or a float: a wrong type) for an integer, the element `k` of an array.
fn replace(default: &toml::Value, x: f64, n: i64, k: usize, as_float: bool) -> toml::Value {
    match default {
        toml::Value::Float(_) => toml::Value::Float(x),
        toml::Value::Integer(_) if as_float => toml::Value::Float(x),
        toml::Value::Integer(_) => toml::Value::Integer(n),
        toml::Value::Array(a) if !a.is_empty() => {
            let mut a = a.clone();
            let k = k % a.len();
            a[k] = replace(&a[k], x, n, k, as_float);
            toml::Value::Array(a)
        }
        // Strings (enums), booleans: a number is a wrong type.
        _ if as_float => toml::Value::Float(x),
        _ => toml::Value::Integer(n),
    }
}

fn toml_doc(table: toml::Table) -> String {
    toml::to_string(&table).expect("a TOML table serialises")
}

/// A Params whose every computation stays cheap (a few hundred RK4 steps a cycle).
fn cheap(p: &Params) -> bool {
    p.substeps_per_cycle <= 400 && p.warmup_cycles <= 20
}

fn all_finite(xs: impl IntoIterator<Item = f64>) -> bool {
    xs.into_iter().all(f64::is_finite)
}

fn averages_finite(a: &flapmav_core::StrokeAverages) -> bool {
    use flapmav_core::Record;
    all_finite(flapmav_core::StrokeAverages::COLUMNS.iter().map(|c| (c.get)(a)))
}

/// The numbers of a JSON value (a serialised output): none may be a NaN that serde wrote as
/// null where a number belongs; `nulls` lists the keys that may be null.
fn json_numbers_finite(v: &serde_json::Value, nulls: &[&str], key: &str) -> Result<(), String> {
    match v {
        serde_json::Value::Null if !nulls.contains(&key) => Err(format!("{key} is null (a NaN?)")),
        serde_json::Value::Number(n) if !n.as_f64().is_some_and(f64::is_finite) => Err(format!("{key} = {n}")),
        serde_json::Value::Array(a) => a.iter().try_for_each(|x| json_numbers_finite(x, nulls, key)),
        serde_json::Value::Object(m) => m.iter().try_for_each(|(k, x)| json_numbers_finite(x, nulls, k)),
        _ => Ok(()),
    }
}

/// An error's message names `name` and is one line.
fn names(e: &Error, name: &str) -> Result<(), TestCaseError> {
    let msg = e.to_string();
    prop_assert!(msg.contains(name), "the error does not name {name}: {msg}");
    prop_assert!(!msg.contains('\n'), "the error is not one line: {msg:?}");
    Ok(())
}

/// The stroke average of the hover command under `p`, if it is cheap: Err or finite.
fn check_average(p: &Params) -> Result<(), TestCaseError> {
    if !cheap(p) {
        return Ok(());
    }
    let cmd = WingCommand { impedance: ImpedanceCommand { krot: 4e-3, psi0: 0.0 }, stroke: Stroke::nominal(p) };
    if let Ok(a) = no_panic("stroke_average", || stroke_average(p, &cmd))? {
        prop_assert!(averages_finite(&a), "{a:?} under {p:?}");
    }
    Ok(())
}

/// Every field of a table set to a nasty value, through a TOML document (which can hold NaN
/// and the infinities): refused naming the field, or valid and computing finite numbers.
fn check_table_field<T: Table + std::fmt::Debug>(
    fields: &[flapmav_core::FieldInfo],
    i: usize,
    x: f64,
    n: i64,
    k: usize,
    as_float: bool,
) -> Result<Option<T>, TestCaseError> {
    let field = &fields[i % fields.len()];
    let defaults = toml::Value::try_from(T::default()).expect("a table serialises to TOML");
    let default = defaults.get(field.name).cloned().unwrap_or(toml::Value::Float(0.0)); // None: an Option
    let mut doc = toml::Table::new();
    doc.insert(field.name.to_owned(), replace(&default, x, n, k, as_float));
    let text = toml_doc(doc);
    match no_panic("from_toml_str", || T::from_toml_str(&text))? {
        Err(e) => names(&e, field.name).map_err(|e| TestCaseError::fail(format!("{e} (document {text:?})")))?,
        Ok(t) => {
            prop_assert!(t.validate().is_ok());
            return Ok(Some(t));
        }
    }
    Ok(None)
}

/// The flight config's numeric leaves: (section, field) of every number or array of numbers.
fn flight_leaves() -> Vec<(String, String)> {
    let v = toml::Value::try_from(FlightConfig::default()).expect("the flight config serialises");
    let mut out = Vec::new();
    for (section, fields) in v.as_table().expect("a table") {
        for (name, value) in fields.as_table().expect("sections are tables") {
            if matches!(value, toml::Value::Float(_) | toml::Value::Integer(_) | toml::Value::Array(_)) {
                out.push((section.clone(), name.clone()));
            }
        }
    }
    out
}

/// A short hover flight (0.1 s) of both baselines: Err or a summary without a NaN.
fn check_flight(p: &Params, f: &FlightConfig) -> Result<(), TestCaseError> {
    if !cheap(p) {
        return Ok(());
    }
    for controller in ["mim", "scfm"] {
        let r = no_panic("fly", || flapmav_core::flight::fly(p, f, controller, "hover", Some(0.1), true))?;
        if let Ok((_, log)) = r {
            let v = serde_json::to_value(&log.summary).expect("a summary serialises");
            json_numbers_finite(&v, &["lost_control_reason", "lost_control_time_s"], "summary")
                .map_err(TestCaseError::fail)?;
        }
    }
    Ok(())
}

/// A few nasty and ordinary f32 actions.
fn nasty_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(1.0f32),
        Just(-1.0f32),
        Just(0.0f32),
        Just(1.0000001f32),
        Just(f32::MIN_POSITIVE / 4.0),
        -1.0f32..=1.0f32,
        -1.0f32..=1.0f32,
        -1.0f32..=1.0f32,
        -2.0f32..2.0f32,
        any::<f32>(),
    ]
}

/// Steps a batch with `actions` (as given: any length) and checks every output.
fn step_and_check(env: &mut BatchEnv, actions: &[f32], threads: usize) -> Result<bool, TestCaseError> {
    let n = env.len();
    let (mut obs, mut final_obs) = (vec![0f32; n * OBS_DIM], vec![0f32; n * OBS_DIM]);
    let (mut reward, mut terminated, mut truncated) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut info = vec![StepInfo::default(); n];
    let out = StepOut {
        obs: &mut obs,
        reward: &mut reward,
        terminated: &mut terminated,
        truncated: &mut truncated,
        info: &mut info,
        final_obs: &mut final_obs,
    };
    let r = no_panic("step", || env.step(actions, out, threads))?;
    match r {
        Err(e) => {
            let msg = e.to_string();
            let bad_len = actions.len() != n * env.action_dim();
            prop_assert!(
                bad_len && msg.contains("actions") || msg.contains("action[") || msg.contains("reset"),
                "{msg}"
            );
            Ok(false)
        }
        Ok(()) => {
            prop_assert!(all_finite(obs.iter().chain(&final_obs).map(|&x| f64::from(x))), "{obs:?}");
            prop_assert!(all_finite(reward.iter().copied()), "{reward:?}");
            for i in &info {
                prop_assert!(all_finite(i.values()), "{i:?}");
            }
            Ok(true)
        }
    }
}

proptest! {
    #![proptest_config(config(CASES))]

    /// Every Params field at a nasty value.
    #[test]
    fn params_fields(i in 0..FIELDS.len(), x in nasty_f64(), n in nasty_int(), k in 0usize..4, as_float in any::<bool>()) {
        if let Some(p) = check_table_field::<Params>(FIELDS, i, x, n, k, as_float)? {
            check_average(&p)?;
        }
    }

    /// Every Params field through the Python path (`with_overrides`, which holds NaN and the
    /// infinities as `Setting::NotFinite`).
    #[test]
    fn params_overrides(i in 0..FIELDS.len(), x in nasty_f64()) {
        let field = &FIELDS[i];
        let setting = match serde_json::Number::from_f64(x) {
            Some(num) => flapmav_core::Setting::Json(serde_json::Value::Number(num)),
            None => flapmav_core::Setting::NotFinite(x),
        };
        let r = no_panic("with_overrides", || Params::default().with_overrides([(field.name.to_owned(), setting)]))?;
        match r {
            Err(e) => names(&e, field.name)?,
            Ok(p) => check_average(&p)?,
        }
    }

    /// Every EnvConfig field at a nasty value; a valid config builds a batch and steps it.
    #[test]
    fn env_fields(i in 0..ENV_FIELDS.len(), x in nasty_f64(), n in nasty_int(), k in 0usize..4, as_float in any::<bool>(), seed in any::<u64>()) {
        if let Some(cfg) = check_table_field::<EnvConfig>(ENV_FIELDS, i, x, n, k, as_float)? {
            if cfg.cycles_per_step <= 4 {
                let r = no_panic("BatchEnv::new", || BatchEnv::new(Params::default(), FlightConfig::default(), cfg, 2, Autoreset::SameStep))?;
                let mut env = r.map_err(|e| TestCaseError::fail(format!("a valid config refused: {e}")))?;
                let mut obs = vec![0f32; 2 * OBS_DIM];
                no_panic("reset", || env.reset(&[Some(seed), None], &mut obs))?.map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert!(all_finite(obs.iter().map(|&x| f64::from(x))));
                let zero = vec![0f32; 2 * env.action_dim()];
                prop_assert!(step_and_check(&mut env, &zero, 1)?);
            }
        }
    }

    /// Every numeric field of the flight config at a nasty value; a valid one flies.
    #[test]
    fn flight_fields(i in 0usize..1000, x in nasty_f64(), n in nasty_int(), k in 0usize..4, as_float in any::<bool>()) {
        let leaves = flight_leaves();
        let (section, name) = &leaves[i % leaves.len()];
        let mut doc = toml::Value::try_from(FlightConfig::default()).expect("serialises");
        let slot = doc.get_mut(section).and_then(|s| s.get_mut(name)).expect("the leaf exists");
        *slot = replace(slot, x, n, k, as_float);
        let text = toml_doc(doc.as_table().cloned().expect("a table"));
        match no_panic("FlightConfig::from_toml_str", || FlightConfig::from_toml_str(&text))? {
            Err(e) => {
                // The validation names section.field; a type error names the field.
                let msg = e.to_string();
                prop_assert!(msg.contains(name.as_str()), "{msg}");
                prop_assert!(!msg.contains('\n'), "{msg:?}");
            }
            Ok(f) => check_flight(&Params::default(), &f)?,
        }
    }

    /// Config documents: unknown keys, wrong types and random text, in TOML and JSON.
    #[test]
    fn config_documents(key in "[a-z_]{1,12}", value in prop_oneof![
        Just("1".to_owned()), Just("-1".to_owned()), Just("1.5".to_owned()), Just("\"x\"".to_owned()),
        Just("true".to_owned()), Just("[1, 2]".to_owned()), Just("{}".to_owned()), Just("nan".to_owned()),
        Just("1e999".to_owned()), Just("null".to_owned()), "[ -~]{0,16}"]) {
        let toml_text = format!("{key} = {value}\n");
        let json_text = format!("{{\"{key}\": {value}}}");
        for text in [&toml_text, &json_text] {
            let is_json = text.starts_with('{');
            let params = no_panic("Params", || if is_json { Params::from_json_str(text) } else { Params::from_toml_str(text) })?;
            let env = no_panic("EnvConfig", || if is_json { EnvConfig::from_json_str(text) } else { EnvConfig::from_toml_str(text) })?;
            let flight = no_panic("FlightConfig", || if is_json { FlightConfig::from_json_str(text) } else { FlightConfig::from_toml_str(text) })?;
            // An unknown key is refused by name; the flight config needs every section.
            if !FIELDS.iter().any(|f| f.name == key) {
                if let Err(e) = &params { if !matches!(e, Error::Config(m) if m.contains("expected") || m.contains("invalid")) { names(e, &key)?; } }
                prop_assert!(params.is_err());
            }
            if !ENV_FIELDS.iter().any(|f| f.name == key) {
                prop_assert!(env.is_err());
            }
            prop_assert!(flight.is_err(), "a flight config of one key was accepted: {text}");
            if let Ok(p) = params { prop_assert!(p.validate().is_ok()); }
            if let Ok(c) = env { prop_assert!(c.validate().is_ok()); }
        }
    }

    /// Random and truncated bytes: never a panic, never an invalid config accepted.
    #[test]
    fn config_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200), cut in 0usize..2000) {
        let text = String::from_utf8_lossy(&bytes).into_owned();
        // The shipped flight config, cut anywhere (at a char boundary).
        let shipped = flapmav_core::control::DEFAULT_FLIGHT_TOML;
        let mut c = cut % (shipped.len() + 1);
        while !shipped.is_char_boundary(c) { c -= 1; }
        let cut_text = &shipped[..c];
        for t in [text.as_str(), cut_text] {
            if let Ok(p) = no_panic("Params toml", || Params::from_toml_str(t))? { prop_assert!(p.validate().is_ok()); }
            if let Ok(p) = no_panic("Params json", || Params::from_json_str(t))? { prop_assert!(p.validate().is_ok()); }
            if let Ok(e) = no_panic("Env toml", || EnvConfig::from_toml_str(t))? { prop_assert!(e.validate().is_ok()); }
            if let Ok(e) = no_panic("Env json", || EnvConfig::from_json_str(t))? { prop_assert!(e.validate().is_ok()); }
            if let Ok(f) = no_panic("Flight toml", || FlightConfig::from_toml_str(t))? { prop_assert!(f.validate().is_ok()); }
            if let Ok(f) = no_panic("Flight json", || FlightConfig::from_json_str(t))? { prop_assert!(f.validate().is_ok()); }
        }
    }

    /// Waypoint paths: non-monotone and duplicate times, NaN, empty, huge; Ok means a
    /// reference that is finite everywhere.
    #[test]
    fn waypoint_paths(points in proptest::collection::vec((nasty_f64(), nasty_f64(), nasty_f64(), nasty_f64()), 0..6),
                      sorted in any::<bool>(), probes in proptest::collection::vec(nasty_f64(), 1..6)) {
        let mut wps: Vec<Waypoint> = points.iter().map(|&(t, x, y, z)| Waypoint { t, x, y, z }).collect();
        if sorted { wps.sort_by(|a, b| a.t.total_cmp(&b.t)); }
        let r = no_panic("from_waypoints", || Maneuver::from_waypoints("p", &wps))?;
        if let Ok(m) = r {
            prop_assert!(m.duration.is_finite() && m.duration > 0.0);
            let mut times: Vec<f64> = probes.clone();
            times.extend(wps.iter().map(|w| w.t));
            times.extend((0..=20).map(|j| m.duration * f64::from(j) / 20.0));
            for t in times {
                let r = no_panic("reference", || m.reference(t))?;
                prop_assert!(all_finite(r.position.iter().chain(&r.velocity).chain(&r.acceleration).copied()),
                    "t = {t}: {r:?} for {wps:?}");
            }
        }
    }

    /// Waypoint files (CSV and TOML) built from arbitrary rows, and random text.
    #[test]
    fn waypoint_files(rows in proptest::collection::vec(proptest::collection::vec(nasty_f64(), 0..5), 0..5),
                      header in prop_oneof![Just("t,x,z"), Just("t,x,y,z"), Just("x,t,z"), Just("t,x"), Just(""), Just("t,t,x,z")],
                      junk in "[ -~\n]{0,40}") {
        let dir = std::env::temp_dir().join(format!("flapmav-prop-wp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a temp dir");
        let csv: String = std::iter::once(header.to_owned())
            .chain(rows.iter().map(|r| r.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(",")))
            .collect::<Vec<_>>().join("\n");
        let toml: String = rows.iter().map(|r| {
            let keys = ["t", "x", "y", "z", "w"];
            let body: Vec<String> = r.iter().zip(keys).map(|(v, k)| format!("{k} = {}", toml::Value::Float(*v))).collect();
            format!("[[waypoint]]\n{}\n", body.join("\n"))
        }).collect();
        for (name, text) in [("a.csv", csv.as_str()), ("b.toml", toml.as_str()), ("c.csv", junk.as_str()), ("d.toml", junk.as_str())] {
            let path = dir.join(name);
            std::fs::write(&path, text).expect("writes");
            if let Ok(m) = no_panic("from_path", || Maneuver::from_path(&path))? {
                for j in 0..=20 {
                    let r = m.reference(m.duration * f64::from(j) / 20.0);
                    prop_assert!(all_finite(r.position.iter().chain(&r.velocity).chain(&r.acceleration).copied()), "{text:?}");
                }
            }
        }
    }

    /// stroke_average on arbitrary commands and params near the defaults.
    #[test]
    fn stroke_average_arbitrary(krot in nasty_f64(), psi0 in nasty_f64(), amp in nasty_f64(), omega in nasty_f64(),
                                split in nasty_f64(), bias in nasty_f64(), which in 0usize..5, scale in -3.0..3.0f64,
                                field in 0..FIELDS.len(), substeps in 8u32..40) {
        let p = Params { substeps_per_cycle: substeps, warmup_cycles: 2, ..Params::default() };
        let n = Stroke::nominal(&p);
        // One argument at a time nasty (so that a check further down is reached), or all.
        let pick = |j: usize, nasty: f64, nominal: f64| if which == j || which == 4 { nasty } else { nominal };
        let cmd = WingCommand {
            impedance: ImpedanceCommand { krot: pick(0, krot, 4e-3), psi0: pick(1, psi0, 0.1) },
            stroke: Stroke { amplitude: pick(2, amp, n.amplitude), omega: pick(3, omega, n.omega), split: pick(2, split, n.split), bias: pick(3, bias, n.bias) },
        };
        match no_panic("stroke_average", || stroke_average(&p, &cmd))? {
            Ok(a) => prop_assert!(averages_finite(&a), "{a:?} for {cmd:?}"),
            Err(Error::OutOfRange { name, .. }) => prop_assert!(["krot", "psi0", "amplitude", "omega", "split", "bias"].contains(&name.as_str()), "{name}"),
            Err(_) => {}
        }
        // The batch, with a nominal command beside it, on any thread count.
        let nominal = WingCommand { impedance: ImpedanceCommand { krot: 4e-3, psi0: 0.0 }, stroke: n };
        for threads in [0, 1, 2] {
            if let Ok(out) = no_panic("stroke_average_batch", || flapmav_core::stroke_average_batch(&p, &[nominal, cmd], threads))? {
                prop_assert!(out.iter().all(averages_finite), "{out:?} for {cmd:?}");
            }
        }
        // A Params float field scaled by 10^scale (and negated sometimes).
        let f = &FIELDS[field];
        let mut map = p.to_map();
        if let Some(v) = map.get(f.name).and_then(serde_json::Value::as_f64) {
            if map[f.name].is_f64() {
                let x = v * 10f64.powf(scale) * if which == 0 { -1.0 } else { 1.0 };
                if let Some(num) = serde_json::Number::from_f64(x) { map.insert(f.name.to_owned(), num.into()); }
                if let Ok(q) = serde_json::from_value::<Params>(serde_json::Value::Object(map)) {
                    let cmd = WingCommand { impedance: ImpedanceCommand { krot: 4e-3, psi0: 0.1 }, stroke: Stroke::nominal(&q) };
                    match no_panic("stroke_average", || stroke_average(&q, &cmd))? {
                        Ok(a) => prop_assert!(averages_finite(&a), "{a:?} for {q:?}"),
                        Err(Error::OutOfRange { name, .. }) => prop_assert!(name == f.name || ["amplitude", "omega", "split", "bias"].contains(&name.as_str()), "{name}"),
                        Err(_) => {}
                    }
                }
            }
        }
    }
}

proptest! {
    // trim runs about a hundred stroke averages: fewer cases.
    #![proptest_config(config(CASES / 4))]

    /// trim on params near the defaults and at nasty values.
    #[test]
    fn trim_arbitrary(field in 0..FIELDS.len(), scale in -2.0..2.0f64, x in nasty_f64(), nasty in any::<bool>()) {
        let f = &FIELDS[field];
        let p = Params { substeps_per_cycle: 16, warmup_cycles: 1, ..Params::default() };
        let mut map = p.to_map();
        let Some(v) = map.get(f.name).and_then(serde_json::Value::as_f64).filter(|_| map[f.name].is_f64()) else { return Ok(()) };
        let x = if nasty { x } else { v * 10f64.powf(scale) };
        let q = match serde_json::Number::from_f64(x) {
            Some(num) => { map.insert(f.name.to_owned(), num.into()); serde_json::from_value::<Params>(serde_json::Value::Object(map)).ok() }
            None => p.with_overrides([(f.name.to_owned(), flapmav_core::Setting::NotFinite(x))]).ok(),
        };
        let Some(q) = q else { return Ok(()) };
        match no_panic("trim", || trim(&q))? {
            Ok(t) => {
                prop_assert!(all_finite([t.k_op, t.lift_N, t.k_peak, t.peak_lift_N]), "{t:?} for {q:?}");
                // Where every flight starts: refused, or finite.
                if let Ok(s) = no_panic("hovering", || flapmav_core::VehicleState::hovering(&q, t.k_op))? {
                    prop_assert!(s.is_finite(), "{s:?} for {q:?}");
                }
            }
            Err(Error::OutOfRange { name, .. }) => prop_assert_eq!(name, f.name),
            Err(_) => {}
        }
    }

    /// The batch: arbitrary actions (NaN, infinities, out of range, wrong lengths), seeds,
    /// sizes, thread counts and actuations.
    #[test]
    fn env_step_arbitrary(n in 1usize..4, scfm in any::<bool>(), seeds in proptest::collection::vec(any::<Option<u64>>(), 0..5),
                          actions in proptest::collection::vec(proptest::collection::vec(nasty_f32(), 0..24), 1..6),
                          threads in prop_oneof![Just(0usize), Just(1), Just(3), Just(usize::MAX)],
                          autoreset in 0usize..3, task in 0usize..flapmav_core::env::Task::ALL.len(), cycles in 1u32..3) {
        let cfg = EnvConfig {
            actuation: if scfm { flapmav_core::env::Actuation::Scfm } else { flapmav_core::env::Actuation::Impedance },
            task: flapmav_core::env::Task::ALL[task],
            cycles_per_step: cycles,
            duration_s: Some(0.2),
            gust_force_N: 1e-3,
            ..EnvConfig::default()
        };
        let p = Params { warmup_cycles: 2, ..Params::default() };
        let mode = Autoreset::ALL[autoreset].1;
        let mut env = no_panic("BatchEnv::new", || BatchEnv::new(p, FlightConfig::default(), cfg, n, mode))?
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        let mut obs = vec![0f32; n * OBS_DIM];
        match no_panic("reset", || env.reset(&seeds, &mut obs))? {
            Ok(()) => { prop_assert_eq!(seeds.len(), n); prop_assert!(all_finite(obs.iter().map(|&x| f64::from(x)))); }
            Err(e) => { prop_assert!(seeds.len() != n, "{e}"); let fill = vec![Some(1); n]; env.reset(&fill, &mut obs).map_err(|e| TestCaseError::fail(e.to_string()))?; }
        }
        for a in &actions {
            // Whole rows of valid length half the time, the raw vector otherwise.
            let dim = env.action_dim();
            let mut whole: Vec<f32> = a.iter().copied().cycle().take(n * dim).collect();
            if whole.len() < n * dim { whole.resize(n * dim, 0.0); }
            let ok = step_and_check(&mut env, a, threads)?;
            let _ = ok || step_and_check(&mut env, &whole, threads)?;
        }
        // Index checks.
        prop_assert!(no_panic("state", || env.state(n).is_err())?);
        prop_assert!(no_panic("duration", || env.duration(usize::MAX).is_err())?);
        let mut row = vec![0f32; OBS_DIM];
        prop_assert!(no_panic("reset_one", || env.reset_one(n, None, &mut row).is_err())?);
        let mut short = vec![0f32; OBS_DIM - 1];
        prop_assert!(no_panic("reset_one", || env.reset_one(0, None, &mut short).is_err())?);
    }
}

/// A huge batch is refused before anything is allocated (it used to abort on the allocation).
#[test]
fn a_huge_batch_is_refused_by_name() {
    for n in [usize::MAX, 1 << 40, 1_000_000_000_000] {
        let r = catch_unwind(|| {
            BatchEnv::new(Params::default(), FlightConfig::default(), EnvConfig::default(), n, Autoreset::Disabled)
        });
        let e = r.expect("no panic").expect_err("refused");
        let msg = e.to_string();
        assert!(msg.contains("num_envs") && msg.contains(&n.to_string()), "{msg}");
    }
}
