//! A fuzz harness on the stable toolchain (cargo-fuzz needs nightly): byte-input targets
//! over the core's entry points, a committed seed corpus, and a deterministic mutator.
//!
//! For each target (see [`TARGETS`]):
//! 1. every file in `fuzz/corpus/<target>/` (the seeds) and in `fuzz/crashes/<target>/` (every
//!    crashing input found so far, kept as a regression once fixed) is replayed;
//! 2. then a seeded mutation loop over the corpus (bit flips, byte insert/delete/overwrite,
//!    chunk duplication, truncation, splices, interesting floats as text and as bytes) runs for
//!    [`DEFAULT_INPUTS`] inputs, or for `FLAPMAV_FUZZ_S` seconds when that is set.
//!
//! A crash is a panic, or a NaN or infinity in an `Ok` output. A new crashing input is written
//! to `fuzz/crashes/<target>/<hash>` and the test fails, as it does when a kept crash still
//! crashes. With `FLAPMAV_FUZZ_CSV=<path>`, one row per target is appended to that CSV
//! (written with its header if absent): `target,engine,seconds,inputs,coverage,crashes_found,
//! crashes_open`; the engine is `rust-mutator` and the coverage is left empty (no coverage
//! instrumentation on stable).
//!
//! `make fuzz` runs:
//! `FLAPMAV_FUZZ_S=<s> FLAPMAV_FUZZ_CSV=<csv> cargo test --release -p flapmav-core --test fuzz -- --nocapture --test-threads 1`

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use flapmav_core::control::FlightConfig;
use flapmav_core::env::{Actuation, Autoreset, BatchEnv, EnvConfig, StepInfo, StepOut, Task, ENV_FIELDS, OBS_DIM};
use flapmav_core::maneuver::{Maneuver, Waypoint};
use flapmav_core::{stroke_average, trim, ImpedanceCommand, Params, Record, Stroke, Table, WingCommand, FIELDS};

/// Mutated inputs per target when `FLAPMAV_FUZZ_S` is not set (the whole file stays well
/// under 30 s in release).
const DEFAULT_INPUTS: usize = 1500;

/// What a target says of one input: Ok, or why its output is bad (a crash).
type Outcome = Result<(), String>;

/// A target: the function of the bytes.
type Target = fn(&[u8]) -> Outcome;

/// The targets, by name.
const TARGETS: [(&str, Target); 6] = [
    ("config_toml", config_toml),
    ("config_json", config_json),
    ("waypoints", waypoints),
    ("stroke_average", stroke_average_target),
    ("trim", trim_target),
    ("env_step", env_step),
];

// ---------------------------------------------------------------------------------------
// Decoding bytes into values.

/// Reads values off the front of the input; past its end every read is a default.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    fn raw<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        for b in &mut out {
            *b = self.u8();
        }
        out
    }

    /// A float near `nominal` (tag < 128: from 0 to 2x, the sign flipped for odd tags past
    /// 120), or any bits at all (tag >= 128: the next 8 bytes).
    fn f64_near(&mut self, nominal: f64) -> f64 {
        let tag = self.u8();
        if tag >= 128 {
            f64::from_le_bytes(self.raw())
        } else {
            let x = nominal * (f64::from(tag) / 64.0);
            if tag > 120 && tag % 2 == 1 {
                -x
            } else {
                x
            }
        }
    }

    /// An action value: in [-1, 1] for tags < 200, any f32 bits otherwise.
    fn f32_action(&mut self) -> f32 {
        let tag = self.u8();
        if tag >= 200 {
            f32::from_le_bytes(self.raw())
        } else {
            f32::from(tag) / 99.5 - 1.0
        }
    }
}

/// How many inputs reached an Ok output (and had it checked): how deep the inputs go.
static CHECKED: AtomicUsize = AtomicUsize::new(0);
/// Whether the current input reached one.
static REACHED: AtomicBool = AtomicBool::new(false);

fn finite(what: &str, xs: impl IntoIterator<Item = f64>) -> Outcome {
    REACHED.store(true, Ordering::Relaxed);
    match xs.into_iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{what}: {x} in an Ok output")),
        None => Ok(()),
    }
}

/// Every float of a table must be finite once it validated.
fn table_finite<T: Table>(what: &str, t: &T) -> Outcome {
    if let Err(e) = t.validate() {
        return Err(format!("{what}: accepted but invalid: {e}"));
    }
    json_finite(what, &serde_json::to_value(t.to_map()).unwrap_or_default())
}

fn json_finite(what: &str, v: &serde_json::Value) -> Outcome {
    match v {
        serde_json::Value::Number(n) => finite(what, [n.as_f64().unwrap_or(f64::NAN)]),
        serde_json::Value::Array(a) => a.iter().try_for_each(|x| json_finite(what, x)),
        serde_json::Value::Object(m) => m.values().try_for_each(|x| json_finite(what, x)),
        _ => Ok(()),
    }
}

/// A flight config that parsed: valid, finite, and both baselines command finite numbers
/// from a few inputs (their limits and clamps run on the config's numbers).
fn flight_finite(f: &FlightConfig) -> Outcome {
    use flapmav_core::control::{ControlInput, Controller, Mim, Scfm};
    use nalgebra::Vector3;
    f.validate().map_err(|e| format!("flight config accepted but invalid: {e}"))?;
    json_finite("flight config", &serde_json::to_value(f).unwrap_or_default())?;
    let p = Params::default();
    let controllers: [Box<dyn Controller>; 2] =
        [Box::new(Mim::trimmed(&p, f, 4.1e-3)), Box::new(Scfm::trimmed(&p, f, 4.1e-3))];
    for (error, roll) in
        [(Vector3::zeros(), 0.0), (Vector3::new(-3.0, 2.0, -1.0), 0.1), (Vector3::new(1e3, -1e3, 1e3), -0.5)]
    {
        let input = ControlInput {
            error,
            error_rate: error * 0.5,
            ref_velocity: Vector3::new(1.0, 0.0, 0.0),
            ref_acceleration: Vector3::zeros(),
            heading: 0.3,
            roll,
            pitch: 0.1,
            pitch_rate: -0.2,
            dk_filtered: 0.05,
            psi0_filtered: -0.02,
        };
        for c in &controllers {
            let cmd = c.command_from(&input);
            let numbers = [cmd.omega, cmd.bias, cmd.split[0], cmd.split[1]];
            let imp = cmd.impedance.iter().flat_map(|i| [i.krot, i.psi0]);
            finite(c.name(), numbers.into_iter().chain(imp))?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The targets.

fn config_toml(data: &[u8]) -> Outcome {
    let text = String::from_utf8_lossy(data);
    if let Ok(p) = Params::from_toml_str(&text) {
        table_finite("Params", &p)?;
    }
    if let Ok(c) = EnvConfig::from_toml_str(&text) {
        table_finite("EnvConfig", &c)?;
    }
    if let Ok(f) = FlightConfig::from_toml_str(&text) {
        flight_finite(&f)?;
    }
    Ok(())
}

fn config_json(data: &[u8]) -> Outcome {
    let text = String::from_utf8_lossy(data);
    if let Ok(p) = Params::from_json_str(&text) {
        table_finite("Params", &p)?;
    }
    if let Ok(c) = EnvConfig::from_json_str(&text) {
        table_finite("EnvConfig", &c)?;
    }
    if let Ok(f) = FlightConfig::from_json_str(&text) {
        flight_finite(&f)?;
    }
    // The Python path: each key of an object as an override.
    if let Ok(serde_json::Value::Object(m)) = serde_json::from_str::<serde_json::Value>(&text) {
        let sections: Vec<(String, serde_json::Value)> = m.into_iter().collect();
        let settings: Vec<_> =
            sections.iter().map(|(k, v)| (k.clone(), flapmav_core::Setting::Json(v.clone()))).collect();
        if let Ok(p) = Params::default().with_overrides(settings.clone()) {
            table_finite("Params overrides", &p)?;
        }
        if let Ok(c) = EnvConfig::default().with_overrides(settings.clone()) {
            table_finite("EnvConfig overrides", &c)?;
        }
        if let Ok(f) = FlightConfig::default().with_sections(sections) {
            flight_finite(&f)?;
        }
    }
    Ok(())
}

/// The reference of a maneuver, sampled over its duration and around it.
fn maneuver_finite(m: &Maneuver) -> Outcome {
    finite("duration", [m.duration])?;
    for j in -1..=41 {
        let t = m.duration * f64::from(j) / 40.0;
        let r = m.reference(t);
        finite(&format!("reference({t})"), r.position.iter().chain(&r.velocity).chain(&r.acceleration).copied())?;
    }
    Ok(())
}

/// First byte: 0 a CSV file, 1 a TOML file, otherwise waypoints as raw floats (t, x, y, z).
fn waypoints(data: &[u8]) -> Outcome {
    let mut b = Bytes(data);
    let kind = b.u8() % 3;
    if kind == 2 {
        let wps: Vec<Waypoint> =
            b.0.chunks(32)
                .map(|c| {
                    let mut r = Bytes(c);
                    Waypoint { t: r.f64_near(1.0), x: r.f64_near(1.0), y: r.f64_near(1.0), z: r.f64_near(1.0) }
                })
                .collect();
        if let Ok(m) = Maneuver::from_waypoints("fuzz", &wps) {
            maneuver_finite(&m)?;
        }
        return Ok(());
    }
    let dir = std::env::temp_dir().join(format!("flapmav-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("temp dir: {e}"))?;
    let path = dir.join(if kind == 0 { "w.csv" } else { "w.toml" });
    std::fs::write(&path, b.0).map_err(|e| format!("temp file: {e}"))?;
    if let Ok(m) = Maneuver::from_path(&path) {
        maneuver_finite(&m)?;
    }
    Ok(())
}

/// Params with one or two fields changed: (field index byte, value) pairs, the substeps
/// and warm-up kept small so that every input is cheap.
fn params_from(b: &mut Bytes<'_>, min_substeps: u32, max_substeps: u32, max_warmup: u32) -> Option<Params> {
    let mut map = Params::default().to_map();
    let changes = b.u8() % 3;
    for _ in 0..changes {
        let f = &FIELDS[usize::from(b.u8()) % FIELDS.len()];
        let v = map[f.name].as_f64().unwrap_or(1.0);
        let x = b.f64_near(v);
        match serde_json::Number::from_f64(x) {
            Some(n) if map[f.name].is_f64() => {
                map.insert(f.name.to_owned(), n.into());
            }
            // NaN and the infinities take the Python path, which must refuse them.
            None => {
                let r = Params::default().with_overrides([(f.name.to_owned(), flapmav_core::Setting::NotFinite(x))]);
                assert!(r.is_err(), "{} = {x} accepted", f.name);
            }
            _ => {}
        }
    }
    let mut p: Params = serde_json::from_value(serde_json::Value::Object(map)).ok()?;
    p.substeps_per_cycle = min_substeps + u32::from(b.u8()) % (max_substeps - min_substeps + 1);
    p.warmup_cycles = u32::from(b.u8()) % (max_warmup + 1);
    Some(p)
}

fn stroke_average_target(data: &[u8]) -> Outcome {
    let mut b = Bytes(data);
    let Some(p) = params_from(&mut b, 8, 72, 5) else { return Ok(()) };
    let n = Stroke::nominal(&p);
    let cmd = WingCommand {
        impedance: ImpedanceCommand { krot: b.f64_near(4e-3), psi0: b.f64_near(0.1) },
        stroke: Stroke {
            amplitude: b.f64_near(n.amplitude),
            omega: b.f64_near(n.omega),
            split: b.f64_near(n.split),
            bias: b.f64_near(0.1),
        },
    };
    if let Ok(a) = stroke_average(&p, &cmd) {
        finite("stroke_average", flapmav_core::StrokeAverages::COLUMNS.iter().map(|c| (c.get)(&a)))?;
    }
    Ok(())
}

fn trim_target(data: &[u8]) -> Outcome {
    let mut b = Bytes(data);
    let Some(p) = params_from(&mut b, 40, 72, 2) else { return Ok(()) };
    if let Ok(t) = trim(&p) {
        finite("trim", [t.k_op, t.lift_N, t.k_peak, t.peak_lift_N])?;
    }
    Ok(())
}

/// Bytes: task, actuation, autoreset, batch size, cycles per step, threads, a duration, up
/// to two EnvConfig fields, seeds, then actions until the input ends.
fn env_step(data: &[u8]) -> Outcome {
    let mut b = Bytes(data);
    let mut cfg = EnvConfig {
        task: Task::ALL[usize::from(b.u8()) % Task::ALL.len()],
        actuation: if b.u8() % 2 == 0 { Actuation::Impedance } else { Actuation::Scfm },
        ..EnvConfig::default()
    };
    let autoreset = Autoreset::ALL[usize::from(b.u8()) % 3].1;
    let n = 1 + usize::from(b.u8() % 4);
    cfg.cycles_per_step = 1 + u32::from(b.u8() % 3);
    let threads = [0, 1, 2, usize::MAX][usize::from(b.u8() % 4)];
    cfg.duration_s = Some(b.f64_near(0.1)).filter(|d| *d != 0.0);
    let mut map = cfg.to_map();
    for _ in 0..b.u8() % 3 {
        let f = &ENV_FIELDS[usize::from(b.u8()) % ENV_FIELDS.len()];
        if let Some(v) = map[f.name].as_f64().filter(|_| map[f.name].is_f64()) {
            if let Some(x) = serde_json::Number::from_f64(b.f64_near(v)) {
                map.insert(f.name.to_owned(), x.into());
            }
        }
    }
    let Ok(cfg) = serde_json::from_value::<EnvConfig>(serde_json::Value::Object(map)) else { return Ok(()) };
    if cfg.validate().is_err() || cfg.duration_s.is_some_and(|d| d > 2.0) {
        return Ok(());
    }
    // Coarser substeps than 60 make the trim's scan diverge (trim.rs): no batch at all.
    let p = Params { substeps_per_cycle: 60, warmup_cycles: 1, ..Params::default() };
    let Ok(mut env) = BatchEnv::new(p, FlightConfig::default(), cfg, n, autoreset) else { return Ok(()) };
    let seeds: Vec<Option<u64>> = (0..n).map(|_| Some(u64::from_le_bytes(b.raw()))).collect();
    let mut obs = vec![0f32; n * OBS_DIM];
    env.reset(&seeds, &mut obs).map_err(|e| format!("reset refused good seeds: {e}"))?;
    finite("reset obs", obs.iter().map(|&x| f64::from(x)))?;
    let dim = env.action_dim();
    let mut steps = 0;
    while !b.0.is_empty() && steps < 40 {
        steps += 1;
        // A length byte: most often a whole batch of actions, sometimes any length.
        let len_tag = b.u8();
        let len = if len_tag < 240 { n * dim } else { usize::from(len_tag - 240) * 3 };
        let actions: Vec<f32> = (0..len).map(|_| b.f32_action()).collect();
        let (mut o, mut fo) = (vec![0f32; n * OBS_DIM], vec![0f32; n * OBS_DIM]);
        let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let mut info = vec![StepInfo::default(); n];
        let out = StepOut {
            obs: &mut o,
            reward: &mut r,
            terminated: &mut te,
            truncated: &mut tr,
            info: &mut info,
            final_obs: &mut fo,
        };
        match env.step(&actions, out, threads) {
            Ok(()) => {
                finite("obs", o.iter().chain(&fo).map(|&x| f64::from(x)))?;
                finite("reward", r.iter().copied())?;
                for i in &info {
                    finite("info", i.values())?;
                }
            }
            Err(e) => {
                let msg = e.to_string();
                if msg.contains("reset()") {
                    env.reset(&vec![None; n], &mut obs).map_err(|e| format!("reset: {e}"))?;
                }
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The engine.

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const INTERESTING_TEXT: [&str; 16] = [
    "nan",
    "inf",
    "-inf",
    "NaN",
    "1e308",
    "-1e308",
    "1e-320",
    "5e-324",
    "0",
    "-0.0",
    "-1",
    "4294967295",
    "4294967296",
    "18446744073709551616",
    "1e999",
    "null",
];
const INTERESTING_F64: [f64; 10] =
    [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX, f64::MIN_POSITIVE, 5e-324, 0.0, -0.0, 1e300];

fn mutate(rng: &mut Rng, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(v.len() + 1);
        match rng.below(10) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = rng.next() as u8;
            }
            2 => v.insert(at, rng.next() as u8),
            3 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = 1 + rng.below(8.min(v.len() - i));
                v.drain(i..i + n);
            }
            4 => v.truncate(at),
            5 if !corpus.is_empty() => {
                // Splice: our head, another input's tail.
                let other = &corpus[rng.below(corpus.len())];
                let from = rng.below(other.len() + 1);
                v.truncate(at);
                v.extend_from_slice(&other[from..]);
            }
            6 => {
                let s = INTERESTING_TEXT[rng.below(INTERESTING_TEXT.len())];
                // Over a number in the text, if there is one here.
                let end = (at..v.len()).find(|&i| !v[i].is_ascii_digit() && v[i] != b'.').unwrap_or(v.len());
                v.splice(at..end, s.bytes());
            }
            7 => {
                let x = INTERESTING_F64[rng.below(INTERESTING_F64.len())];
                let end = (at + 8).min(v.len());
                v.splice(at..end, x.to_le_bytes());
                // And a tag that makes the decoders take raw bits.
                if at > 0 {
                    v[at - 1] |= 0x80;
                }
            }
            8 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = 1 + rng.below(16.min(v.len() - i));
                let chunk = v[i..i + n].to_vec();
                v.splice(at..at, chunk);
            }
            _ if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = v[i].wrapping_add(1 + rng.below(3) as u8);
            }
            _ => v.push(rng.next() as u8),
        }
    }
    v.truncate(4096);
    v
}

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

fn read_dir(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.file_name().is_some_and(|n| !n.to_string_lossy().starts_with('.')))
        .collect();
    files.sort();
    files.into_iter().filter_map(|p| std::fs::read(&p).ok().map(|d| (p, d))).collect()
}

fn hash_name(data: &[u8]) -> String {
    let mut h = DefaultHasher::new();
    data.hash(&mut h);
    format!("crash-{:016x}", h.finish())
}

/// Runs one input: None if it is fine, Some(why) if it crashes.
fn run(target: Target, data: &[u8]) -> Option<String> {
    REACHED.store(false, Ordering::Relaxed);
    let result = catch_unwind(AssertUnwindSafe(|| target(data)));
    if REACHED.load(Ordering::Relaxed) {
        CHECKED.fetch_add(1, Ordering::Relaxed);
    }
    match result {
        Ok(Ok(())) => None,
        Ok(Err(why)) => Some(why),
        Err(e) => Some(format!(
            "panic: {}",
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                .unwrap_or_default()
        )),
    }
}

/// What one target's run found.
struct Report {
    seconds: f64,
    inputs: usize,
    checked: usize,
    found: usize,
    open: Vec<String>,
}

fn fuzz_target(name: &str, target: Target, budget: Option<Duration>) -> Report {
    let t0 = Instant::now();
    let checked0 = CHECKED.load(Ordering::Relaxed);
    let crashes_dir = fuzz_dir().join("crashes").join(name);
    let seeds = read_dir(&fuzz_dir().join("corpus").join(name));
    assert!(!seeds.is_empty(), "fuzz/corpus/{name}/ holds no seed");
    let kept = read_dir(&crashes_dir);
    let mut open = Vec::new();
    let mut inputs = 0;
    for (path, data) in seeds.iter().chain(&kept) {
        inputs += 1;
        if let Some(why) = run(target, data) {
            open.push(format!("{}: {why}", path.display()));
        }
    }
    let mut found = kept.len();
    let mut corpus: Vec<Vec<u8>> = seeds.into_iter().chain(kept).map(|(_, d)| d).collect();
    let mut h = DefaultHasher::new();
    name.hash(&mut h);
    let mut rng = Rng(h.finish() | 1);
    let mut mutated = 0;
    loop {
        match budget {
            Some(b) if t0.elapsed() >= b => break,
            None if mutated >= DEFAULT_INPUTS => break,
            _ => {}
        }
        let base = corpus[rng.below(corpus.len())].clone();
        let input = mutate(&mut rng, &base, &corpus);
        mutated += 1;
        inputs += 1;
        if let Some(why) = run(target, &input) {
            let file = crashes_dir.join(hash_name(&input));
            if !file.exists() {
                found += 1;
                let _ = std::fs::create_dir_all(&crashes_dir);
                let _ = std::fs::write(&file, &input);
                open.push(format!("{} (new): {why}", file.display()));
            }
        } else if corpus.len() < 256 && rng.below(16) == 0 {
            // Keep some of the inputs that passed, to walk further from the seeds (no coverage
            // feedback on stable: a random share of them).
            corpus.push(input);
        }
    }
    let checked = CHECKED.load(Ordering::Relaxed) - checked0;
    Report { seconds: t0.elapsed().as_secs_f64(), inputs, checked, found, open }
}

fn append_csv(path: &Path, rows: &[(String, Report)]) -> std::io::Result<()> {
    let new = !path.exists() || std::fs::metadata(path)?.len() == 0;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path)?;
    if new {
        writeln!(f, "target,engine,seconds,inputs,coverage,crashes_found,crashes_open")?;
    }
    for (name, r) in rows {
        writeln!(f, "{name},rust-mutator,{:.3},{},,{},{}", r.seconds, r.inputs, r.found, r.open.len())?;
    }
    Ok(())
}

#[test]
fn fuzz() {
    let budget = std::env::var("FLAPMAV_FUZZ_S").ok().map(|s| {
        let secs: f64 =
            s.trim().parse().unwrap_or_else(|_| panic!("FLAPMAV_FUZZ_S = {s:?} is not a number of seconds"));
        assert!(secs.is_finite() && secs >= 0.0, "FLAPMAV_FUZZ_S = {secs} is outside the allowed range [0, inf)");
        Duration::from_secs_f64(secs)
    });
    // The targets' panics are caught and reported; the default hook would print each one.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut rows = Vec::new();
    for (name, target) in TARGETS {
        let r = fuzz_target(name, target, budget);
        println!(
            "fuzz {name}: {} inputs in {:.2} s ({} Ok outputs checked), {} crashes found, {} open",
            r.inputs,
            r.seconds,
            r.checked,
            r.found,
            r.open.len()
        );
        rows.push((name.to_owned(), r));
    }
    std::panic::set_hook(hook);
    if let Ok(csv) = std::env::var("FLAPMAV_FUZZ_CSV") {
        append_csv(Path::new(&csv), &rows).unwrap_or_else(|e| panic!("cannot write {csv}: {e}"));
    }
    let open: Vec<&String> = rows.iter().flat_map(|(_, r)| &r.open).collect();
    assert!(
        open.is_empty(),
        "{} crashing inputs:\n{}",
        open.len(),
        open.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
    );
}
