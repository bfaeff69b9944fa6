//! Smooth references (MODEL.md §7): the segments that the thesis's maneuvers are made of,
//! and user waypoints.
//!
//! Every maneuver starts hovering at the origin. A reference is a chain of segments, each
//! smooth with continuous velocity and acceleration at its joints: minimum-jerk moves
//! between points where the vehicle is at rest, an arc whose angle follows a minimum-jerk
//! profile, and a cruise whose speed ramps up along a minimum-jerk profile.
//!
//! The built-in maneuvers are not listed here: each is a row of the task registry (the
//! `task` module, one layer up), which builds it from these segments and looks it up by name
//! (`Maneuver::builtin`, `Maneuver::named`, `MANEUVERS`).

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{check_field, Error, Range};
use crate::fields::{Column, Record};

/// Where the vehicle should be at one instant, in world axes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// Position (m).
    pub position: Vector3<f64>,
    /// Velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Acceleration (m/s^2).
    pub acceleration: Vector3<f64>,
}

impl Record for Reference {
    const COLUMNS: &'static [Column<Self>] = &[
        Column::new("x_m", "m", "position, world X", |r| r.position.x),
        Column::new("y_m", "m", "position, world Y", |r| r.position.y),
        Column::new("z_m", "m", "position, world Z", |r| r.position.z),
        Column::new("vx_mps", "m/s", "velocity, world X", |r| r.velocity.x),
        Column::new("vy_mps", "m/s", "velocity, world Y", |r| r.velocity.y),
        Column::new("vz_mps", "m/s", "velocity, world Z", |r| r.velocity.z),
    ];
}

impl Reference {
    pub(crate) fn at_rest(position: Vector3<f64>) -> Self {
        Reference { position, velocity: Vector3::zeros(), acceleration: Vector3::zeros() }
    }
}

/// A point of a user's path: be at `position` at time `t`, at rest.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// Time (s).
    pub t: f64,
    /// Forward position X (m).
    pub x: f64,
    /// Lateral position Y (m), left positive; the baselines do not control it.
    #[serde(default)]
    pub y: f64,
    /// Height Z (m).
    pub z: f64,
}

/// The minimum-jerk profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1] and its first
/// two derivatives in tau.
fn min_jerk(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (t3 * (10.0 - 15.0 * t + 6.0 * t2), 30.0 * t2 * (1.0 - t) * (1.0 - t), 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t))
}

/// One piece of a reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) enum Segment {
    /// Rest to rest from `from` to `to` over [t0, t1].
    Move { t0: f64, t1: f64, from: Vector3<f64>, to: Vector3<f64> },
    /// Along the circle of `centre` and `radius` in the X-Z plane, the angle (from +X toward
    /// +Z) going from `from` to `to` (rad) with a minimum-jerk profile over [t0, t1].
    Arc { t0: f64, t1: f64, centre: Vector3<f64>, radius: f64, from: f64, to: f64 },
    /// Z from `start` down (or up) by `drop` over [t0, t1] with one minimum-jerk profile,
    /// while X swings through `swings` (offsets from `start`, m, evenly spaced in time,
    /// rest to rest between them, the last one 0).
    Zigzag { t0: f64, t1: f64, start: Vector3<f64>, drop: f64, swings: Vec<f64> },
    /// From rest at `start` along +X, the speed rising to `speed` over [t0, t1] with a
    /// minimum-jerk profile, then held.
    Cruise { t0: f64, t1: f64, start: Vector3<f64>, speed: f64 },
}

impl Segment {
    fn start(&self) -> f64 {
        match *self {
            Segment::Move { t0, .. }
            | Segment::Arc { t0, .. }
            | Segment::Zigzag { t0, .. }
            | Segment::Cruise { t0, .. } => t0,
        }
    }

    fn eval(&self, t: f64) -> Reference {
        match self {
            Segment::Zigzag { t0, t1, start, drop, swings } => {
                let z = Segment::Move { t0: *t0, t1: *t1, from: *start, to: start - Vector3::z() * *drop }.eval(t);
                let leg = (t1 - t0) / swings.len() as f64;
                let i = (((t - t0) / leg).floor().max(0.0) as usize).min(swings.len() - 1);
                let from = if i == 0 { 0.0 } else { swings[i - 1] };
                let leg_start = t0 + leg * i as f64;
                let x = Segment::Move {
                    t0: leg_start,
                    t1: leg_start + leg,
                    from: Vector3::x() * from,
                    to: Vector3::x() * swings[i],
                }
                .eval(t);
                Reference {
                    position: z.position + x.position,
                    velocity: z.velocity + x.velocity,
                    acceleration: z.acceleration + x.acceleration,
                }
            }
            &Segment::Move { t0, t1, from, to } => {
                let (s, ds, dds) = min_jerk((t - t0) / (t1 - t0));
                let d = to - from;
                let span = t1 - t0;
                Reference { position: from + d * s, velocity: d * (ds / span), acceleration: d * (dds / (span * span)) }
            }
            &Segment::Arc { t0, t1, centre, radius, from, to } => {
                let (s, ds, dds) = min_jerk((t - t0) / (t1 - t0));
                let span = t1 - t0;
                let theta = from + (to - from) * s;
                let w = (to - from) * ds / span;
                let dw = (to - from) * dds / (span * span);
                let (sin, cos) = theta.sin_cos();
                let radial = Vector3::new(cos, 0.0, sin);
                let tangent = Vector3::new(-sin, 0.0, cos);
                Reference {
                    position: centre + radial * radius,
                    velocity: tangent * (radius * w),
                    acceleration: tangent * (radius * dw) - radial * (radius * w * w),
                }
            }
            &Segment::Cruise { t0, t1, start, speed } => {
                let span = t1 - t0;
                let tau = ((t - t0) / span).max(0.0);
                let x = if tau <= 1.0 {
                    // Integral of the minimum-jerk speed profile: 2.5 tau^4 - 3 tau^5 + tau^6.
                    speed * span * tau.powi(4) * (2.5 - 3.0 * tau + tau * tau)
                } else {
                    speed * span * 0.5 + speed * (t - t1)
                };
                let (s, ds, _) = min_jerk(tau);
                Reference {
                    position: start + Vector3::x() * x,
                    velocity: Vector3::x() * (speed * s),
                    acceleration: Vector3::x() * (speed * ds / span),
                }
            }
        }
    }
}

/// A reference trajectory: a named chain of segments, at rest at the origin before the
/// first and holding the last one's end after it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Maneuver {
    /// Its name, e.g. "square".
    pub name: String,
    /// How long a flight of it lasts by default (s).
    pub duration: f64,
    segments: Vec<Segment>,
}

/// The shortest leg between two waypoints (s). Far below a stroke cycle; it keeps the
/// reference's acceleration finite.
pub const MIN_LEG_S: f64 = 1e-6;

/// The largest |X|, |Y|, |Z| of a waypoint (m): 1000 km.
pub const MAX_COORDINATE_M: f64 = 1e6;

/// A point of the X-Z plane (Y = 0).
pub(crate) fn p3(x: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, 0.0, z)
}

/// Rest-to-rest moves through `points` = (t, X, Z), starting at the origin at t = 0.
pub(crate) fn moves(points: &[(f64, f64, f64)]) -> Vec<Segment> {
    let mut segments = Vec::new();
    let mut prev = (0.0, Vector3::zeros());
    for &(t, x, z) in points {
        let to = p3(x, z);
        if to != prev.1 {
            segments.push(Segment::Move { t0: prev.0, t1: t, from: prev.1, to });
        }
        prev = (t, to);
    }
    segments
}

impl Maneuver {
    /// The maneuver `name` of `duration` (s): the chain of `segments`.
    pub(crate) fn from_segments(name: &str, duration: f64, segments: Vec<Segment>) -> Self {
        Maneuver { name: name.to_owned(), duration, segments }
    }

    /// Forward flight: hover at the origin until `t0`, then along +X, the speed rising to
    /// `speed_mps` by `t1` with a minimum-jerk profile and held until `duration`.
    pub fn cruise(name: &str, t0: f64, t1: f64, speed_mps: f64, duration: f64) -> Self {
        let segments = vec![Segment::Cruise { t0, t1, start: Vector3::zeros(), speed: speed_mps }];
        Maneuver { name: name.to_owned(), duration, segments }
    }

    /// Rest-to-rest minimum-jerk moves through `waypoints` (times strictly increasing, the
    /// first at t > 0; the vehicle starts at the origin at t = 0). The flight lasts 1 s
    /// past the last waypoint.
    pub fn from_waypoints(name: &str, waypoints: &[Waypoint]) -> Result<Self, Error> {
        if waypoints.is_empty() {
            return Err(Error::Invalid("a waypoint path needs at least one waypoint".into()));
        }
        let mut t_prev = 0.0;
        let mut from = Vector3::zeros();
        let mut segments = Vec::new();
        for (i, w) in waypoints.iter().enumerate() {
            if ![w.t, w.x, w.y, w.z].iter().all(|v| v.is_finite()) {
                return Err(Error::Invalid(format!("waypoint {i} = {w:?} is not finite")));
            }
            if w.t <= t_prev {
                return Err(Error::Invalid(format!(
                    "waypoint {i}: t = {} s must be later than {t_prev} s (the start, or the waypoint before)",
                    w.t
                )));
            }
            // A leg shorter than MIN_LEG_S, or a coordinate beyond MAX_COORDINATE_M, would give a
            // reference whose acceleration d s''/T^2 overflows (or T^2 underflows to 0): a NaN.
            if w.t - t_prev < MIN_LEG_S {
                return Err(Error::Invalid(format!(
                    "waypoint {i}: t = {:?} s must be at least {MIN_LEG_S:?} s later than {t_prev:?} s (the start, or the waypoint before)",
                    w.t
                )));
            }
            for (axis, v) in [("x", w.x), ("y", w.y), ("z", w.z)] {
                let range = Range::Closed(-MAX_COORDINATE_M, MAX_COORDINATE_M);
                check_field(&format!("waypoint {i}: {axis}"), v, range, "m")?;
            }
            let to = Vector3::new(w.x, w.y, w.z);
            segments.push(Segment::Move { t0: t_prev, t1: w.t, from, to });
            (t_prev, from) = (w.t, to);
        }
        Ok(Maneuver { name: name.to_owned(), duration: t_prev + 1.0, segments })
    }

    /// Reads waypoints from a TOML file (`[[waypoint]]` tables with t, x, z and optional y)
    /// or a CSV file (a header naming t, x, z and optionally y, then one row per waypoint).
    pub fn from_path(path: &Path) -> Result<Self, Error> {
        let in_file = |m: String| Error::Config(format!("{}: {m}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|e| in_file(format!("cannot read: {e}")))?;
        let waypoints = match path.extension().and_then(|e| e.to_str()) {
            Some("toml") => {
                #[derive(Deserialize)]
                #[serde(deny_unknown_fields)]
                struct File {
                    waypoint: Vec<Waypoint>,
                }
                let one_line = |e: toml::de::Error| e.message().split_whitespace().collect::<Vec<_>>().join(" ");
                toml::from_str::<File>(&text).map_err(|e| in_file(one_line(e)))?.waypoint
            }
            Some("csv") => parse_csv(&text).map_err(in_file)?,
            other => return Err(in_file(format!("extension {other:?} is not one of \"toml\", \"csv\""))),
        };
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("waypoints");
        Self::from_waypoints(name, &waypoints).map_err(|e| in_file(e.to_string()))
    }

    /// The reference at time `t` (s).
    pub fn reference(&self, t: f64) -> Reference {
        match self.segments.iter().rev().find(|s| s.start() <= t) {
            Some(seg) => seg.eval(t),
            None => Reference::at_rest(Vector3::zeros()),
        }
    }
}

fn parse_csv(text: &str) -> Result<Vec<Waypoint>, String> {
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#'));
    let header: Vec<&str> = lines.next().ok_or("the file is empty")?.split(',').map(str::trim).collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (Some(ct), Some(cx), Some(cz)) = (col("t"), col("x"), col("z")) else {
        return Err(format!("the header {header:?} must name the columns t, x and z (y is optional)"));
    };
    let cy = col("y");
    lines
        .enumerate()
        .map(|(i, line)| {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != header.len() {
                return Err(format!("row {}: {} columns, where the header has {}", i + 1, cells.len(), header.len()));
            }
            let get = |c: usize| -> Result<f64, String> {
                // In range: the row has as many cells as the header, which named column c.
                cells[c].parse().map_err(|e| format!("row {}, column {:?}: {e}", i + 1, header[c]))
            };
            Ok(Waypoint { t: get(ct)?, x: get(cx)?, y: cy.map(get).transpose()?.unwrap_or(0.0), z: get(cz)? })
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Velocity and acceleration are the derivatives of position, everywhere.
    pub(crate) fn check_smooth(m: &Maneuver) {
        let h = 1e-5;
        let mut t = 0.0;
        while t < m.duration {
            let (a, b, c) = (m.reference(t - h), m.reference(t), m.reference(t + h));
            let v = (c.position - a.position) / (2.0 * h);
            let acc = (c.velocity - a.velocity) / (2.0 * h);
            assert!((v - b.velocity).norm() < 1e-4 * (1.0 + b.velocity.norm()), "{} v at {t}", m.name);
            assert!((acc - b.acceleration).norm() < 1e-3 * (1.0 + b.acceleration.norm()), "{} a at {t}", m.name);
            t += 0.0123;
        }
    }

    #[test]
    fn waypoints_whose_reference_would_not_be_finite_are_refused() {
        // Found by tests/properties.rs: a leg of 1e-300 s gave T^2 = 0 and a NaN acceleration;
        // coordinates of 1e308 m overflowed the move's length.
        let w = |t: f64, x: f64| Waypoint { t, x, y: 0.0, z: 0.0 };
        let e = Maneuver::from_waypoints("p", &[w(1e-300, 5e-309)]).unwrap_err().to_string();
        assert!(e.contains("waypoint 0: t = ") && e.contains("at least 1e-6 s"), "{e}");
        let e = Maneuver::from_waypoints("p", &[w(1.0, 1e308), w(2.0, -1e308)]).unwrap_err().to_string();
        assert!(e.starts_with("waypoint 0: x = 1e308 m") && e.contains("[-1000000, 1000000] m"), "{e}");
        let m = Maneuver::from_waypoints("p", &[w(MIN_LEG_S, MAX_COORDINATE_M), w(2.0 * MIN_LEG_S, -MAX_COORDINATE_M)])
            .unwrap();
        for t in [0.0, 0.5e-6, 1e-6, 1.5e-6, 2e-6, 1.0] {
            let r = m.reference(t);
            assert!(r.position.iter().chain(&r.velocity).chain(&r.acceleration).all(|x| x.is_finite()), "{t}: {r:?}");
        }
    }

    #[test]
    fn waypoints_from_csv_and_toml() {
        let dir = std::env::temp_dir().join(format!("flapmav-wp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("hop.csv");
        std::fs::write(&csv, "t,x,z\n2,0,1\n4,1,1\n").unwrap();
        let toml = dir.join("hop.toml");
        std::fs::write(&toml, "[[waypoint]]\nt = 2\nx = 0\nz = 1\n[[waypoint]]\nt = 4\nx = 1\nz = 1\n").unwrap();
        let (a, b) = (Maneuver::from_path(&csv).unwrap(), Maneuver::from_path(&toml).unwrap());
        assert_eq!(a, b);
        assert_eq!(a.duration, 5.0);
        assert!((a.reference(4.5).position - p3(1.0, 1.0)).norm() < 1e-12);
        check_smooth(&a);
        std::fs::write(&csv, "t,x,z\n2,0,1\n1,1,1\n").unwrap();
        assert!(Maneuver::from_path(&csv).unwrap_err().to_string().contains("must be later"));
        std::fs::write(&csv, "t,x,z\n2,0,1,7\n").unwrap();
        assert!(Maneuver::from_path(&csv)
            .unwrap_err()
            .to_string()
            .contains("row 1: 4 columns, where the header has 3"));
        std::fs::write(&csv, "t,x\n2,0\n").unwrap();
        assert!(Maneuver::from_path(&csv).unwrap_err().to_string().contains("t, x and z"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
