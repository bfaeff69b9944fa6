//! The task registry: one row per task ([`TASKS`]), from which everything that names a task
//! or a built-in maneuver derives.
//!
//! A task is what the episodes of an environment fly: its name is the environment's id
//! (`FlapMAV-<name>-v<ENV_VERSION>`) and the `task` setting of its config. A row holds the
//! name, a one-line doc and the reference: either a built-in maneuver of MODEL.md §7 (its
//! own name, as `flapmav fly --maneuver` takes it, its default length and the function that
//! chains its segments), or a function that draws a new path for every episode from the
//! episode's generator. From the table come the handle [`Task`] (a row's index: its name in
//! configs, serde and Python), the list of tasks ([`Task::ALL`], [`Task::NAMES`]), the allowed
//! values of the `task` setting, the built-in maneuvers ([`MANEUVERS`],
//! [`Maneuver::builtin`], [`Maneuver::named`]) and the messages that list them.
//!
//! **Adding a task** is one row of [`TASKS`] and its reference function, both in this file:
//! `TaskSpec::maneuver("Name", "name", duration_s, "doc", segments)` with a
//! `fn segments() -> Vec<Segment>` built from the segments of [`crate::maneuver`] (the
//! built-in ones below are examples), or `TaskSpec::random("Name", "doc", draw)` with a
//! `fn draw(&mut StdRng) -> Maneuver`. Nothing else names a task. The environments of the
//! other tasks return what they returned, so `ENV_VERSION` stays.
//!
//! This module sits above [`crate::maneuver`] (which knows no task) and below the
//! environments, which fly a [`Task`].

use std::fmt;
use std::path::Path;

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::Rng;
use serde::de::{self, Deserializer, EnumAccess, Unexpected, VariantAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::error::{Error, Range};
use crate::fields::checked_by_serde;
use crate::maneuver::{moves, p3, Maneuver, Segment, Waypoint};

/// Every task, in the order of the environment ids: the one table.
pub const TASKS: &[TaskSpec] = &[
    TaskSpec::maneuver("Hover", "hover", 1.0, "Hover at the origin.", hover),
    TaskSpec::maneuver("Square", "square", 10.0, "The 1 m square.", square),
    TaskSpec::maneuver("Line", "line", 7.0, "The line of slope 1.", line),
    TaskSpec::maneuver("Circle", "circle", 8.0, "The partial circle.", circle),
    TaskSpec::maneuver(
        "TakeoffDescent",
        "takeoff-descent",
        15.0,
        "Takeoff to 10 m and the zigzag descent.",
        takeoff_descent,
    ),
    TaskSpec::maneuver("Forward", "forward", 25.0, "Forward flight to 10 m/s.", forward),
    TaskSpec::maneuver("Turn", "turn", 10.0, "The turn to a point 2 m to the side.", turn),
    TaskSpec::random("RandomWaypoints", "A new random smooth path every episode.", random_path),
    TaskSpec::random(
        "RandomRegimes",
        "Every regime of the maneuvers: RandomWaypoints' paths, long dashes to 10 m/s, climbs and descents of up to 10 m.",
        random_regimes,
    ),
];

// The built-in maneuvers of MODEL.md §7, in the order of the thesis, each the segments of its
// row (the row holds its length). "turn" is not the thesis's: it needs the steering mode of
// §6.2.1.

/// 1. Hover at the origin for 1 s.
fn hover() -> Vec<Segment> {
    Vec::new()
}

/// 2. A 1 m square in the X-Z plane: takeoff, forward, descent, back.
fn square() -> Vec<Segment> {
    moves(&[(0.5, 0.0, 0.0), (2.5, 0.0, 1.0), (4.5, 1.0, 1.0), (6.5, 1.0, 0.0), (8.5, 0.0, 0.0)])
}

/// 3. A line of slope 1: from t = 1 s to X = Z = 1 m by t = 3 s; hold to 4 s; back by 6 s.
fn line() -> Vec<Segment> {
    moves(&[(1.0, 0.0, 0.0), (3.0, 1.0, 1.0), (4.0, 1.0, 1.0), (6.0, 0.0, 0.0)])
}

/// 4. Three quarters of a 0.5 m circle in the X-Z plane, from the origin (its lowest point)
///    forward, up over the top and down to its back, then home.
fn circle() -> Vec<Segment> {
    use std::f64::consts::PI;
    vec![
        Segment::Arc { t0: 1.0, t1: 5.0, centre: p3(0.0, 0.5), radius: 0.5, from: -PI / 2.0, to: PI },
        Segment::Move { t0: 5.0, t1: 7.0, from: p3(-0.5, 0.5), to: Vector3::zeros() },
    ]
}

/// 5. Takeoff to Z = 10 m within 4 s, hover 1 s, then a zigzag descent to 5 m within 4 s, X
///    going back and forth by 0.25 m; 15 s in all.
fn takeoff_descent() -> Vec<Segment> {
    let mut s = moves(&[(0.5, 0.0, 0.0), (4.5, 0.0, 10.0)]);
    s.push(Segment::Zigzag { t0: 5.5, t1: 9.5, start: p3(0.0, 10.0), drop: 5.0, swings: vec![0.25, -0.25, 0.25, 0.0] });
    s
}

/// 6. Forward flight: accelerate to a sustained 10 m/s at constant height. The specification says
///    about 15 s; 25 s shows the steady state (speed, height and pitch settled).
fn forward() -> Vec<Segment> {
    // As Maneuver::cruise builds it: hover until 1 s, 10 m/s reached at 7 s.
    vec![Segment::Cruise { t0: 1.0, t1: 7.0, start: Vector3::zeros(), speed: 10.0 }]
}

/// 7. A turn: hover 1 s, then to a point 2 m to the left (world +Y, 90 deg off the heading)
///    by t = 5 s, and hold it until t = 10 s. Flying it needs steering.
fn turn() -> Vec<Segment> {
    vec![Segment::Move { t0: 1.0, t1: 5.0, from: Vector3::zeros(), to: Vector3::new(0.0, 2.0, 0.0) }]
}

/// A random reference for RandomWaypoints, drawn from `rng`:
/// - three episodes in four, a smooth 3-D path: 3 to 5 rest-to-rest waypoints within X, Y in
///   [-1.5, 1.5] m and Z in [0, 1.5] m, and home at the end, each leg lasting 1 to 2 s plus
///   1 s per metre (peak accelerations up to about 1.5 m/s^2, the square's is 1.4). A
///   waypoint to the side needs a turn or a roll, as the Turn maneuver does;
/// - one in four, a dash: hover for 1 s, then forward flight along +X to a speed uniform in
///   [2, 10] m/s, reached over 0.6 s per m/s (the Forward maneuver's 10 m/s in 6 s) and held
///   for 3 to 8 s.
fn random_path(rng: &mut StdRng) -> Maneuver {
    if rng.gen_range(0..4) == 0 {
        let speed = rng.gen_range(2.0..=10.0);
        let reached = 1.0 + 0.6 * speed;
        return Maneuver::cruise("random-dash", 1.0, reached, speed, reached + rng.gen_range(3.0..8.0));
    }
    let n = rng.gen_range(3..=5);
    let (mut t, mut at) = (0.5, Vector3::zeros());
    let mut points = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let to = if i < n {
            Vector3::new(rng.gen_range(-1.5..1.5), rng.gen_range(-1.5..1.5), rng.gen_range(0.0..1.5))
        } else {
            Vector3::zeros()
        };
        t += rng.gen_range(1.0..2.0) + (to - at).norm();
        points.push(Waypoint { t, x: to.x, y: to.y, z: to.z });
        at = to;
    }
    Maneuver::from_waypoints("random-waypoints", &points).expect("the random path is well formed")
}

/// The peak acceleration of a rest-to-rest minimum-jerk move, per metre moved and per
/// square second of its duration: 10 / sqrt(3).
const MIN_JERK_PEAK: f64 = 5.773_502_691_896_258;

/// A random reference for RandomRegimes, the generalist's task: every regime that the
/// built-in maneuvers fly, drawn from `rng`:
/// - one episode in two, RandomWaypoints' reference ([`random_path`]);
/// - one in four, a long dash: hover for 1 s, then forward flight along +X to a speed
///   uniform in [2, 10] m/s, reached over 0.6 s per m/s as in RandomWaypoints' dashes, and
///   held for 20 to 25 s (the Forward maneuver holds its 10 m/s for 18 s);
/// - one in four, a climb and a descent: hover for 0.5 s, climb to a height uniform in
///   [2, 10] m, hold it for 1 s, then descend by half to all of it, hold for 1 s. Each move
///   is rest-to-rest minimum-jerk and lasts 1 to 1.5 times the time that keeps its peak
///   acceleration within the take-off's (10 m in 4 s, 3.6 m/s^2).
fn random_regimes(rng: &mut StdRng) -> Maneuver {
    match rng.gen_range(0..4) {
        0 | 1 => random_path(rng),
        2 => {
            let speed = rng.gen_range(2.0..=10.0);
            let reached = 1.0 + 0.6 * speed;
            Maneuver::cruise("random-long-dash", 1.0, reached, speed, reached + rng.gen_range(20.0..=25.0))
        }
        _ => {
            let height = rng.gen_range(2.0..=10.0);
            let drop = height * rng.gen_range(0.5..=1.0);
            // The fastest move of `metres` whose peak acceleration is the take-off's.
            let takeoff_peak = MIN_JERK_PEAK * 10.0 / (4.0 * 4.0);
            let fastest = |metres: f64| (MIN_JERK_PEAK * metres / takeoff_peak).sqrt();
            let climbed = 0.5 + fastest(height) * rng.gen_range(1.0..=1.5);
            let descended = climbed + 1.0 + fastest(drop) * rng.gen_range(1.0..=1.5);
            let at = |t: f64, z: f64| Waypoint { t, x: 0.0, y: 0.0, z };
            let points = [at(0.5, 0.0), at(climbed, height), at(climbed + 1.0, height), at(descended, height - drop)];
            Maneuver::from_waypoints("random-climb", &points).expect("the climb is well formed")
        }
    }
}

/// Where a task's reference comes from.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// A built-in maneuver: its name, its default length (s) and its segments.
    Maneuver { name: &'static str, duration_s: f64, segments: fn() -> Vec<Segment> },
    /// A new path every episode, drawn from the episode's generator.
    Random(fn(&mut StdRng) -> Maneuver),
}

/// One task: a row of [`TASKS`].
#[derive(Clone, Copy, Debug)]
pub struct TaskSpec {
    /// Its name, in the environment ids (`FlapMAV-<name>-v<ENV_VERSION>`) and in configs.
    pub name: &'static str,
    /// What its episodes fly, in a line.
    pub doc: &'static str,
    source: Source,
}

impl TaskSpec {
    /// The row of a task that flies the built-in maneuver `maneuver` (its name as `flapmav
    /// fly --maneuver` takes it), `duration_s` long by default, chained by `segments`.
    const fn maneuver(
        name: &'static str,
        maneuver: &'static str,
        duration_s: f64,
        doc: &'static str,
        segments: fn() -> Vec<Segment>,
    ) -> Self {
        TaskSpec { name, doc, source: Source::Maneuver { name: maneuver, duration_s, segments } }
    }

    /// The row of a task whose every episode flies a new path, drawn by `draw`.
    const fn random(name: &'static str, doc: &'static str, draw: fn(&mut StdRng) -> Maneuver) -> Self {
        TaskSpec { name, doc, source: Source::Random(draw) }
    }

    /// The name of its built-in maneuver; None for a path drawn per episode.
    pub const fn maneuver_name(&self) -> Option<&'static str> {
        match self.source {
            Source::Maneuver { name, .. } => Some(name),
            Source::Random(_) => None,
        }
    }

    /// Its default episode length (s); None for a path drawn per episode (each lasts its own).
    pub const fn duration_s(&self) -> Option<f64> {
        match self.source {
            Source::Maneuver { duration_s, .. } => Some(duration_s),
            Source::Random(_) => None,
        }
    }

    /// Whether every episode flies a new path (drawn by [`TaskSpec::reference`]).
    pub const fn is_random(&self) -> bool {
        matches!(self.source, Source::Random(_))
    }

    /// The reference of an episode: the built-in maneuver (`rng` unused), or a path drawn
    /// from `rng`.
    pub fn reference(&self, rng: &mut StdRng) -> Maneuver {
        match self.source {
            Source::Maneuver { name, duration_s, segments } => Maneuver::from_segments(name, duration_s, segments()),
            Source::Random(draw) => draw(rng),
        }
    }
}

/// The number of built-in maneuvers: the rows of [`TASKS`] that fly one.
const fn maneuver_count() -> usize {
    let (mut n, mut i) = (0, 0);
    while i < TASKS.len() {
        if TASKS[i].maneuver_name().is_some() {
            n += 1;
        }
        i += 1;
    }
    n
}

/// The names of the built-in maneuvers (§7), in the order of [`TASKS`] (the thesis's).
/// "turn" is not the thesis's: it needs the steering mode of §6.2.1.
pub const MANEUVERS: [&str; maneuver_count()] = {
    let mut names = [""; maneuver_count()];
    let (mut n, mut i) = (0, 0);
    while i < TASKS.len() {
        if let Some(name) = TASKS[i].maneuver_name() {
            names[n] = name;
            n += 1;
        }
        i += 1;
    }
    names
};

impl Maneuver {
    /// A built-in maneuver by name (see [`MANEUVERS`]), or a waypoint file: a `.toml` or
    /// `.csv` path (see [`Maneuver::from_path`]). Any other text is refused with the names
    /// of the built-in maneuvers.
    pub fn named(name_or_path: &str) -> Result<Self, Error> {
        if !MANEUVERS.contains(&name_or_path) && (name_or_path.ends_with(".toml") || name_or_path.ends_with(".csv")) {
            Self::from_path(Path::new(name_or_path))
        } else {
            Self::builtin(name_or_path)
        }
    }

    /// A built-in maneuver of §7 by name (see [`MANEUVERS`]): the reference of its row of
    /// [`TASKS`].
    pub fn builtin(name: &str) -> Result<Self, Error> {
        let built = TASKS.iter().find_map(|t| match t.source {
            Source::Maneuver { name: m, duration_s, segments } if m == name => {
                Some(Maneuver::from_segments(m, duration_s, segments()))
            }
            _ => None,
        });
        built.ok_or_else(|| {
            Error::Invalid(format!(
                "maneuver {name:?} is not one of {}",
                MANEUVERS.map(|m| format!("{m:?}")).join(", ")
            ))
        })
    }
}

/// Which task the episodes fly: a handle onto its row of [`TASKS`], known everywhere else
/// (configs, serde, Python, messages) by its name.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Task(usize);

impl Task {
    /// Every task, in the order of the environment ids (of [`TASKS`]).
    pub const ALL: [Task; TASKS.len()] = {
        let mut all = [Task(0); TASKS.len()];
        let mut i = 0;
        while i < all.len() {
            all[i] = Task(i);
            i += 1;
        }
        all
    };

    /// The names of every task, in the same order.
    pub const NAMES: [&'static str; TASKS.len()] = {
        let mut names = [""; TASKS.len()];
        let mut i = 0;
        while i < names.len() {
            names[i] = TASKS[i].name;
            i += 1;
        }
        names
    };

    /// The allowed values of a `task` setting: [`Task::NAMES`].
    pub const RANGE: Range = Range::Names(&Task::NAMES);

    /// Hover, the default task.
    pub const HOVER: Task = Task::of("Hover");

    /// The task of a name known when the code is written, for constants: it panics (at
    /// compile time, in a constant) if no row has that name. [`Task::named`] checks.
    pub const fn of(name: &str) -> Task {
        let mut i = 0;
        while i < TASKS.len() {
            if same(TASKS[i].name.as_bytes(), name.as_bytes()) {
                return Task(i);
            }
            i += 1;
        }
        panic!("no task of that name in TASKS")
    }

    /// The task of a name, e.g. "Hover".
    pub fn named(name: &str) -> Result<Task, Error> {
        let i = Task::NAMES.iter().position(|n| *n == name);
        i.map(Task).ok_or_else(|| Error::Invalid(format!("task = {name:?} is not {}", Task::RANGE)))
    }

    /// Its row of [`TASKS`].
    pub const fn spec(self) -> &'static TaskSpec {
        &TASKS[self.0]
    }

    /// Its name, as in the environment ids (`FlapMAV-<name>-v<ENV_VERSION>`) and in configs.
    pub const fn name(self) -> &'static str {
        self.spec().name
    }

    /// The built-in maneuver of a task, if it has one.
    pub const fn maneuver_name(self) -> Option<&'static str> {
        self.spec().maneuver_name()
    }
}

/// Whether two byte strings are equal (`==` is not const).
const fn same(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

impl fmt::Debug for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

checked_by_serde!(Task);

// Serde: a task is its name, exactly as the unit variant of a derived enum would be (so the
// messages about a bad one are those of serde's derive: "unknown variant `x`, expected one of
// `Hover`, ...").

impl Serialize for Task {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_unit_variant("Task", self.0 as u32, self.name())
    }
}

impl<'de> Deserialize<'de> for Task {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_enum("Task", &Task::NAMES, TaskVisitor)
    }
}

/// A task's name (or its index) in a serialised enum.
struct TaskIdentifier(Task);

impl<'de> Deserialize<'de> for TaskIdentifier {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_identifier(IdentifierVisitor).map(TaskIdentifier)
    }
}

struct IdentifierVisitor;

impl Visitor<'_> for IdentifierVisitor {
    type Value = Task;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("variant identifier")
    }

    fn visit_u64<E: de::Error>(self, value: u64) -> Result<Task, E> {
        match usize::try_from(value) {
            Ok(i) if i < TASKS.len() => Ok(Task(i)),
            _ => Err(E::invalid_value(
                Unexpected::Unsigned(value),
                &format!("variant index 0 <= i < {}", TASKS.len()).as_str(),
            )),
        }
    }

    fn visit_str<E: de::Error>(self, value: &str) -> Result<Task, E> {
        Task::NAMES.iter().position(|n| *n == value).map(Task).ok_or_else(|| E::unknown_variant(value, &Task::NAMES))
    }

    fn visit_bytes<E: de::Error>(self, value: &[u8]) -> Result<Task, E> {
        match Task::NAMES.iter().position(|n| n.as_bytes() == value) {
            Some(i) => Ok(Task(i)),
            None => Err(E::unknown_variant(&String::from_utf8_lossy(value), &Task::NAMES)),
        }
    }
}

struct TaskVisitor;

impl<'de> Visitor<'de> for TaskVisitor {
    type Value = Task;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("enum Task")
    }

    fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<Task, A::Error> {
        let (TaskIdentifier(task), variant) = data.variant()?;
        variant.unit_variant()?;
        Ok(task)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::maneuver::tests::check_smooth;
    use crate::maneuver::Reference;

    #[test]
    fn the_table_derives_the_lists_and_names_are_unique() {
        let names: Vec<&str> = TASKS.iter().map(|t| t.name).collect();
        assert_eq!(Task::NAMES.to_vec(), names);
        assert_eq!(Task::ALL.map(Task::name).to_vec(), names);
        let maneuvers: Vec<&str> = TASKS.iter().filter_map(TaskSpec::maneuver_name).collect();
        assert_eq!(MANEUVERS.to_vec(), maneuvers);
        for list in [&names, &maneuvers] {
            let mut sorted = list.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), list.len(), "a name twice in {list:?}");
        }
        for (i, t) in Task::ALL.into_iter().enumerate() {
            assert_eq!(t.spec().name, TASKS[i].name);
            assert_eq!(Task::named(t.name()).unwrap(), t);
            assert_eq!(Task::of(t.name()), t);
            assert_eq!(format!("{t:?}"), t.name());
            assert_eq!(t.spec().is_random(), t.maneuver_name().is_none());
            assert_eq!(t.spec().is_random(), t.spec().duration_s().is_none());
            assert!(!t.spec().doc.is_empty() && !t.spec().doc.contains('\n'), "{t:?}");
        }
        assert_eq!(Task::HOVER.name(), "Hover");
        let e = Task::named("Loop").unwrap_err().to_string();
        assert!(e.starts_with("task = \"Loop\" is not one of \"Hover\", \"Square\", "), "{e}");
    }

    #[test]
    fn every_builtin_starts_at_rest_at_the_origin_and_is_smooth() {
        for t in TASKS.iter().filter(|t| !t.is_random()) {
            let name = t.maneuver_name().unwrap();
            let m = Maneuver::builtin(name).unwrap();
            assert_eq!((m.name.as_str(), Some(m.duration)), (name, t.duration_s()));
            assert_eq!(m, t.reference(&mut StdRng::seed_from_u64(0)));
            assert_eq!(m.reference(0.0), Reference::at_rest(Vector3::zeros()), "{name}");
            check_smooth(&m);
        }
    }

    #[test]
    fn every_random_task_draws_smooth_paths_from_rest_at_the_origin() {
        for t in TASKS.iter().filter(|t| t.is_random()) {
            let mut rng = StdRng::seed_from_u64(3);
            for _ in 0..20 {
                let m = t.reference(&mut rng);
                assert_eq!(m.reference(0.0), Reference::at_rest(Vector3::zeros()), "{}", t.name);
                check_smooth(&m);
            }
        }
    }

    #[test]
    fn the_maneuvers_go_where_the_thesis_says() {
        let line = Maneuver::builtin("line").unwrap();
        assert!((line.reference(3.0).position - p3(1.0, 1.0)).norm() < 1e-12);
        assert!(line.reference(6.5).position.norm() < 1e-12);
        let td = Maneuver::builtin("takeoff-descent").unwrap();
        assert!((td.reference(4.5).position.z - 10.0).abs() < 1e-12);
        assert!((td.reference(12.0).position.z - 5.0).abs() < 1e-12);
        let fwd = Maneuver::builtin("forward").unwrap();
        assert!((fwd.reference(10.0).velocity.x - 10.0).abs() < 1e-12);
        assert_eq!(fwd, Maneuver::cruise("forward", 1.0, 7.0, 10.0, 25.0));
        let turn = Maneuver::builtin("turn").unwrap();
        assert!((turn.reference(5.0).position - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-12);
        let circle = Maneuver::builtin("circle").unwrap();
        for t in [1.5, 2.5, 3.5, 4.5] {
            assert!(((circle.reference(t).position - p3(0.0, 0.5)).norm() - 0.5).abs() < 1e-12);
        }
        let e = Maneuver::builtin("loop").unwrap_err().to_string();
        let listed = MANEUVERS.map(|m| format!("\"{m}\"")).join(", ");
        assert_eq!(e, format!("maneuver \"loop\" is not one of {listed}"));
        assert!(e.contains("\"square\""));
    }

    #[test]
    fn a_task_is_its_name_in_every_format() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct Doc {
            task: Task,
        }
        for t in Task::ALL {
            assert_eq!(serde_json::to_value(t).unwrap(), serde_json::Value::String(t.name().into()));
            assert_eq!(serde_json::from_value::<Task>(t.name().into()).unwrap(), t);
            let text = toml::to_string(&Doc { task: t }).unwrap();
            assert_eq!(text, format!("task = \"{}\"\n", t.name()));
            assert_eq!(toml::from_str::<Doc>(&text).unwrap(), Doc { task: t });
        }
        // The messages are serde's derive's: the names listed, or the types it takes.
        let e = serde_json::from_value::<Task>("Loop".into()).unwrap_err().to_string();
        let listed = Task::NAMES.map(|n| format!("`{n}`")).join(", ");
        assert_eq!(e, format!("unknown variant `Loop`, expected one of {listed}"));
        let e = serde_json::from_value::<Task>(5.into()).unwrap_err().to_string();
        assert_eq!(e, "invalid type: integer `5`, expected string or map");
        assert_eq!(Task::RANGE.to_string(), format!("one of {}", Task::NAMES.map(|n| format!("{n:?}")).join(", ")));
    }

    #[test]
    fn random_paths_are_three_dimensional_gentle_and_sometimes_dashes() {
        let mut rng = StdRng::seed_from_u64(7);
        let (mut dashes, mut lateral) = (0, 0);
        for _ in 0..400 {
            let m = random_path(&mut rng);
            let steps = (m.duration / 0.01) as usize;
            let refs: Vec<_> = (0..=steps).map(|i| m.reference(i as f64 * 0.01)).collect();
            let peak_accel = refs.iter().map(|r| r.acceleration.norm()).fold(0.0, f64::max);
            let top_speed = refs.iter().map(|r| r.velocity.norm()).fold(0.0, f64::max);
            let widest = refs.iter().map(|r| r.position.y.abs()).fold(0.0, f64::max);
            // The Forward maneuver's peak is 1.875 * 10 m/s / 6 s = 3.125 m/s^2, a dash's too.
            let most = if m.name == "random-dash" { 3.13 } else { 1.6 };
            assert!(peak_accel < most, "{}: peak acceleration {peak_accel} m/s^2", m.name);
            if m.name == "random-dash" {
                dashes += 1;
                assert!((2.0..=10.0 + 1e-9).contains(&top_speed), "dash at {top_speed} m/s");
                assert_eq!(widest, 0.0);
            } else {
                assert!(top_speed < 2.0, "a waypoint path at {top_speed} m/s");
                assert!(refs.last().unwrap().position.norm() < 1e-12, "the path ends at home");
                lateral += usize::from(widest > 0.5);
            }
        }
        assert!((70..130).contains(&dashes), "{dashes} dashes in 400");
        assert!(lateral > 200, "only {lateral} of the waypoint paths go 0.5 m to the side");
    }

    #[test]
    fn random_regimes_hold_long_dashes_and_climb_and_descend_up_to_10_m_no_steeper_than_the_takeoff() {
        let mut rng = StdRng::seed_from_u64(11);
        let mut kinds = std::collections::BTreeMap::new();
        let takeoff = Maneuver::builtin("takeoff-descent").unwrap();
        let peak = |m: &Maneuver| {
            (0..=(m.duration / 0.005) as usize)
                .map(|i| m.reference(i as f64 * 0.005).acceleration.norm())
                .fold(0.0, f64::max)
        };
        let takeoff_peak = peak(&takeoff);
        for _ in 0..400 {
            let m = random_regimes(&mut rng);
            *kinds.entry(m.name.clone()).or_insert(0) += 1;
            let refs: Vec<_> = (0..=(m.duration / 0.01) as usize).map(|i| m.reference(i as f64 * 0.01)).collect();
            let top_speed = refs.iter().map(|r| r.velocity.norm()).fold(0.0, f64::max);
            match m.name.as_str() {
                "random-long-dash" => {
                    assert!((2.0..=10.0 + 1e-9).contains(&top_speed), "dash at {top_speed} m/s");
                    let held = refs.iter().filter(|r| (r.velocity.x - top_speed).abs() < 1e-9).count() as f64 * 0.01;
                    assert!((19.9..=25.1).contains(&held), "held {held} s at {top_speed} m/s");
                }
                "random-climb" => {
                    let top = refs.iter().map(|r| r.position.z).fold(0.0, f64::max);
                    let end = refs.last().unwrap().position;
                    assert!((2.0..=10.0).contains(&top) && end.x == 0.0 && end.y == 0.0, "{top} {end:?}");
                    assert!((-1e-12..=0.5 * top + 1e-12).contains(&end.z), "descended from {top} m to {} m", end.z);
                    assert!(
                        peak(&m) <= takeoff_peak * (1.0 + 1e-3),
                        "{} against the take-off's {takeoff_peak}",
                        peak(&m)
                    );
                }
                _ => assert!(m.name == "random-waypoints" || m.name == "random-dash", "{}", m.name),
            }
        }
        let count = |k: &str| kinds.get(k).copied().unwrap_or(0);
        assert!(
            (70..130).contains(&count("random-long-dash")) && (70..130).contains(&count("random-climb")),
            "{kinds:?}"
        );
        assert!((150..250).contains(&(count("random-waypoints") + count("random-dash"))), "{kinds:?}");
    }
}
