"""The drift while yawing toward a target (issue 30, item 4; ``flapmav drift``), as data.

The thesis says that while the vehicle yaws toward a target it drifts sideways, and that the
drift "is smaller in our proposed method" (MIM). This study flies a family of turns with
both controllers as the thesis has them (its steering, MODEL.md §6; no roll loop) and
measures the drift of each with :func:`flapmav_env.study.flight.turn_row`.

**The family.** Targets on the left (world +Y) and on the right (−Y), at ``DISTANCES_M``
(1, 2, 3 and 4 m) and at ``BEARINGS_DEG`` (45°, 90° and 135°) off the initial heading
(+X), at the start's height: 24 turns. Each is a waypoint maneuver (rest-to-rest
minimum-jerk moves from the origin, ``flapmav_core::maneuver::Maneuver::from_waypoints``,
flown through a waypoint ``.toml`` as ``flapmav fly`` flies one), timed as the built-in
``turn`` is and scaled to the distance as it is: hover ``HOVER_S`` (1 s), then the move in
``MOVE_S_PER_M`` (2 s) per metre, then hold the target for ``HOLD_S_PER_M`` (2.5 s) per
metre; the built-in ``turn`` (2 m at 90° to the left: move from 1 s to 5 s, 10 s in all)
is the family's 2 m, 90°, left member.

**The two vehicles.** The pitch trim of both controllers is the stroke bias β_φ (the pitch
loop of MODEL.md §6): the nominal vehicle, whose stroke axes sit ``u0`` = 5.8 mm ahead of
its centre of mass (§1, §3.2), hovers at β_φ of about −7°, and at a non-zero β_φ the yaw
command (ψ0 or δ set apart on the two wings) also rolls the body. The what-if without that
coupling moves the pitch trim from β_φ to the body: the centre of mass is moved (``u0``,
a ``Params`` override) to where the vehicle hovers at β_φ ≈ 0. :func:`zero_bias_u0` finds
it by a secant root find on the mean, over both controllers, of the filtered stroke bias
over the last second of a ``HOVER_FLIGHT_S`` (3 s) hover flight, to within
``BIAS_TOL_DEG`` (0.01°); the two controllers' own hover biases there differ from that
mean by about a tenth of a degree (their trims differ slightly), which ``flapmav drift``
reports.

A row of the table (``COLUMNS``) is one turn flown by one controller on one vehicle:
the turn (side, distance, bearing, target), the vehicle (``vehicle``, ``u0_m``) and
``turn_row``'s figures (``variant`` is the steering, always ``"thesis"`` here).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs.config import FlightConfig, Params
from .flight import CONTROLLERS, TURN_COLUMNS, Flight, fly, turn_row

SIDES: tuple[str, ...] = ("left", "right")
DISTANCES_M: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
BEARINGS_DEG: tuple[float, ...] = (45.0, 90.0, 135.0)
#: The allowed target distances (m): above 0, at most this.
MAX_DISTANCE_M = 50.0
#: The allowed bearings off the heading (°): [0, 180].
MAX_BEARING_DEG = 180.0

#: The timing of a turn, the built-in ``turn``'s: hover (s), the move (s per metre of the
#: distance), the hold at the target (s per metre).
HOVER_S = 1.0
MOVE_S_PER_M = 2.0
HOLD_S_PER_M = 2.5

#: The two vehicles: the nominal one (the stroke bias's roll coupling) and the one whose
#: centre of mass is moved to hover at zero stroke bias (without it).
NOMINAL = "nominal"
MOVED_COM = "moved-com"
VEHICLES: tuple[str, ...] = (NOMINAL, MOVED_COM)

#: The steering: the thesis's, no roll loop.
STEERING = "thesis"

#: The hover flight whose stroke bias the root find reads (s), and the window at its end
#: over which it is averaged (s).
HOVER_FLIGHT_S = 3.0
HOVER_WINDOW_S = 1.0
#: The root find stops once the mean hover bias is within this of zero (°).
BIAS_TOL_DEG = 0.01

COLUMNS: tuple[str, ...] = (
    "vehicle",
    "u0_m",
    "side",
    "distance_m",
    "bearing_deg",
    "target_x_m",
    "target_y_m",
    *TURN_COLUMNS,
)


@dataclass(frozen=True)
class Turn:
    """One turn: to a target ``distance_m`` away, ``bearing_deg`` off the initial heading
    (+X), on ``side`` (left = world +Y), at the start's height; hover ``hover_s``, move in
    ``move_s``, hold ``hold_s``."""

    side: str
    distance_m: float
    bearing_deg: float
    hover_s: float = HOVER_S
    move_s: float = 0.0
    hold_s: float = 0.0

    @property
    def target(self) -> tuple[float, float]:
        """The target's world X and Y (m)."""
        b = math.radians(self.bearing_deg)
        sign = 1.0 if self.side == "left" else -1.0
        x, y = self.distance_m * math.cos(b), sign * self.distance_m * math.sin(b)
        # cos(pi/2) is 6e-17, not 0: a target at 90 deg lies on the Y axis exactly.
        return tuple(0.0 if abs(v) < 1e-12 * self.distance_m else v for v in (x, y))  # type: ignore[return-value]

    @property
    def duration_s(self) -> float:
        return self.hover_s + self.move_s + self.hold_s

    @property
    def name(self) -> str:
        return f"turn-{self.side}-{self.distance_m:g}m-{self.bearing_deg:g}deg"

    def waypoint_toml(self) -> str:
        """The turn as a waypoint file (``[[waypoint]]`` tables): at the origin until the
        hover's end, at the target by the move's; the hold is the flight's ``duration_s``."""
        x, y = self.target
        points = [(self.hover_s, 0.0, 0.0), (self.hover_s + self.move_s, x, y)]
        return "".join(f"[[waypoint]]\nt = {t!r}\nx = {px!r}\ny = {py!r}\nz = 0.0\n" for t, px, py in points)


def _check(name: str, values: Sequence[float], low: float, high: float, low_open: bool, unit: str) -> None:
    if not values:
        raise ValueError(f"{name}: at least one value is needed")
    for v in values:
        ok = math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
        if not ok:
            interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
            raise ValueError(f"{name} = {v:g} is outside the allowed range {interval} {unit}")


def family(
    distances_m: Sequence[float] = DISTANCES_M,
    bearings_deg: Sequence[float] = BEARINGS_DEG,
    sides: Sequence[str] = SIDES,
    *,
    hover_s: float = HOVER_S,
    move_s_per_m: float = MOVE_S_PER_M,
    hold_s_per_m: float = HOLD_S_PER_M,
) -> list[Turn]:
    """The turns, side by side, then distance, then bearing. A distance must be in
    (0, ``MAX_DISTANCE_M``] m, a bearing in [0, 180]°; the timing is the module docs'
    unless the arguments change it (shorter flights for tests)."""
    _check("distance_m", list(distances_m), 0.0, MAX_DISTANCE_M, True, "m")
    _check("bearing_deg", list(bearings_deg), 0.0, MAX_BEARING_DEG, False, "deg")
    for s in sides:
        if s not in SIDES:
            raise ValueError(f"side = {s!r} is not one of {', '.join(SIDES)}")
    for name, v in (("hover_s", hover_s), ("move_s_per_m", move_s_per_m), ("hold_s_per_m", hold_s_per_m)):
        _check(name, [v], 0.0, 1e3, True, "s" if name == "hover_s" else "s/m")
    return [
        Turn(s, float(d), float(b), hover_s, move_s_per_m * d, hold_s_per_m * d)
        for s in sides
        for d in distances_m
        for b in bearings_deg
    ]


def fly_turn(
    controller: str,
    turn: Turn,
    *,
    params: Params | None = None,
    gains: str | Path | Mapping[str, Any] | FlightConfig | None = None,
    folder: Path | None = None,
) -> Flight:
    """Flies ``turn`` with ``controller`` through its waypoint file (written into ``folder``,
    or a temporary one)."""
    if folder is None:
        with tempfile.TemporaryDirectory() as tmp:
            return fly_turn(controller, turn, params=params, gains=gains, folder=Path(tmp))
    path = folder / f"{turn.name}.toml"
    if not path.exists():
        path.write_text(turn.waypoint_toml())
    return fly(controller, path, duration_s=turn.duration_s, params=params, gains=gains)


def hover_bias(
    controller: str,
    params: Params | None = None,
    *,
    duration_s: float = HOVER_FLIGHT_S,
    window_s: float = HOVER_WINDOW_S,
    gains: str | Path | Mapping[str, Any] | FlightConfig | None = None,
) -> float:
    """The steady stroke bias (rad) of ``controller``'s hover: the mean filtered β_φ over the
    last ``window_s`` of a ``duration_s`` hover flight."""
    h = fly(controller, "hover", duration_s=duration_s, params=params, gains=gains).history
    t = h["t_s"]
    return float(h["bias"][t >= t[-1] - window_s].mean())


@dataclass(frozen=True)
class ZeroBias:
    """Where the vehicle hovers at zero stroke bias: ``u0_m``, its parameters, each
    controller's hover bias there (rad), their mean, and the secant's evaluations."""

    u0_m: float
    params: Params
    biases: dict[str, float]
    mean_bias: float
    evaluations: int


def zero_bias_u0(
    params: Params | None = None,
    controllers: Sequence[str] = CONTROLLERS,
    *,
    tol_deg: float = BIAS_TOL_DEG,
    max_iter: int = 30,
    duration_s: float = HOVER_FLIGHT_S,
    gains: str | Path | Mapping[str, Any] | FlightConfig | None = None,
) -> ZeroBias:
    """The ``u0`` at which the mean over ``controllers`` of the hover bias
    (:func:`hover_bias`) is within ``tol_deg`` of zero: a secant root find from the
    vehicle's own ``u0`` and ``u0 = 0``. Raises ``RuntimeError`` if it does not converge."""
    base = params if params is not None else _core.Params()

    def biases(u0: float) -> dict[str, float]:
        p = base.replace(u0=u0)
        return {c: hover_bias(c, p, duration_s=duration_s, gains=gains) for c in controllers}

    def mean(b: dict[str, float]) -> float:
        return float(np.mean(list(b.values())))

    tol = math.radians(tol_deg)
    a = base.u0
    b = 0.0 if a != 0.0 else -1e-3
    ba, bb = biases(a), biases(b)
    fa, fb = mean(ba), mean(bb)
    evaluations = 2
    if abs(fa) <= tol:
        return ZeroBias(a, base.replace(u0=a), ba, fa, evaluations)
    for _ in range(max_iter):
        if abs(fb) <= tol:
            return ZeroBias(b, base.replace(u0=b), bb, fb, evaluations)
        if fb == fa:
            break
        a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
        bb = biases(b)
        fb = mean(bb)
        evaluations += 1
    raise RuntimeError(f"the zero-bias u0 root find did not converge within {max_iter} steps (last u0 = {b:g} m)")


@dataclass
class DriftStudy:
    """The study's result: the rows (``COLUMNS``), the zero-bias vehicle, the nominal
    vehicle's hover biases (rad) and the family flown."""

    rows: list[dict[str, Any]]
    zero: ZeroBias
    nominal_u0_m: float
    nominal_biases: dict[str, float]
    turns: list[Turn]


def study(
    turns: Sequence[Turn] | None = None,
    *,
    params: Params | None = None,
    gains: str | Path | Mapping[str, Any] | FlightConfig | None = None,
    controllers: Sequence[str] = CONTROLLERS,
    progress: bool = True,
    workers: int | None = None,
) -> DriftStudy:
    """Flies ``turns`` (default: :func:`family`) with each controller on both vehicles (the
    nominal one and the one of :func:`zero_bias_u0`), in parallel threads; rows in the order
    vehicle, turn, controller."""
    from tqdm import tqdm

    turns = list(family() if turns is None else turns)
    base = params if params is not None else _core.Params()
    zero = zero_bias_u0(base, controllers, gains=gains)
    nominal_biases = {c: hover_bias(c, base, gains=gains) for c in controllers}
    vehicles = {NOMINAL: base, MOVED_COM: zero.params}
    jobs = [(v, t, c) for v in VEHICLES for t in turns for c in controllers]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    rows = []
    with (
        tempfile.TemporaryDirectory() as tmp,
        ThreadPoolExecutor(workers) as pool,
        tqdm(total=len(jobs), desc="drift", unit="flight", disable=not progress) as bar,
    ):
        folder = Path(tmp)
        for t in turns:
            (folder / f"{t.name}.toml").write_text(t.waypoint_toml())
        futures = [pool.submit(fly_turn, c, t, params=vehicles[v], gains=gains, folder=folder) for v, t, c in jobs]
        for (v, t, _), f in zip(jobs, futures):
            x, y = t.target
            row = {
                "vehicle": v,
                "u0_m": vehicles[v].u0,
                "side": t.side,
                "distance_m": t.distance_m,
                "bearing_deg": t.bearing_deg,
                "target_x_m": x,
                "target_y_m": y,
            }
            row.update(turn_row(f.result(), STEERING))
            rows.append(row)
            bar.update()
    return DriftStudy(rows, zero, base.u0, nominal_biases, turns)


def _key(r: Mapping[str, Any]) -> tuple[str, str, float, float]:
    return (r["vehicle"], r["side"], r["distance_m"], r["bearing_deg"])


def _compared(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str, float, float], dict[str, float]]:
    """The drifts per turn and vehicle, by controller, of the turns that every controller
    flew to the end: a flight that lost control ended early, and its drift is not comparable."""
    by: dict[tuple[str, str, float, float], dict[str, float]] = {}
    lost: set[tuple[str, str, float, float]] = set()
    for r in rows:
        by.setdefault(_key(r), {})[r["controller"]] = r["drift_m"]
        if r["lost_control"]:
            lost.add(_key(r))
    return {k: v for k, v in by.items() if k not in lost and len(v) > 1}


def compared_turns(rows: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """Per vehicle: on how many turns every controller kept control (the turns that
    :func:`less_drift_counts` compares)."""
    counts = {r["vehicle"]: 0 for r in rows}
    for vehicle, *_ in _compared(rows):
        counts[vehicle] += 1
    return counts


def less_drift_counts(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], int]:
    """Per (vehicle, controller): on how many turns that controller drifts strictly less
    than every other controller flying the same turn on the same vehicle, among the turns
    on which every controller kept control."""
    counts = {(r["vehicle"], r["controller"]): 0 for r in rows}
    for (vehicle, *_), drifts in _compared(rows).items():
        for c, d in drifts.items():
            if all(d < o for k, o in drifts.items() if k != c):
                counts[(vehicle, c)] += 1
    return counts


#: The columns of the per-(vehicle, controller) summary.
SUMMARY_COLUMNS = (
    "vehicle",
    "u0_m",
    "controller",
    "turns",
    "mean_drift_m",
    "max_drift_m",
    "drifts_less_on",
    "reached",
    "lost_control",
)


def summary_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per (vehicle, controller): the turns flown, the mean and largest drift (over every
    turn, a flight that lost control up to its end), on how many turns it drifts less than
    the other controller (:func:`less_drift_counts`), how many it reached and on how many
    it lost control."""
    counts = less_drift_counts(rows)
    out = []
    for vehicle, controller in dict.fromkeys((r["vehicle"], r["controller"]) for r in rows):
        mine = [r for r in rows if r["vehicle"] == vehicle and r["controller"] == controller]
        drift = np.array([r["drift_m"] for r in mine])
        out.append(
            {
                "vehicle": vehicle,
                "u0_m": mine[0]["u0_m"],
                "controller": controller,
                "turns": len(mine),
                "mean_drift_m": float(drift.mean()),
                "max_drift_m": float(drift.max()),
                "drifts_less_on": counts[(vehicle, controller)],
                "reached": sum(r["reach_time_s"] is not None for r in mine),
                "lost_control": sum(bool(r["lost_control"]) for r in mine),
            }
        )
    return out


_VEHICLE_TEXT = {NOMINAL: "with the coupling (nominal vehicle)", MOVED_COM: "without it (CoM moved)"}


def markdown(result: DriftStudy) -> str:
    """``drift.md``: the summary per (vehicle, controller), the counts as a sentence, the
    zero-bias vehicle, and the drift per turn."""
    rows = result.rows
    summary = summary_rows(rows)
    lines = [
        "| vehicle | u0 (mm) | controller | turns | mean drift (m) | max drift (m) | drifts less on (turns both kept control on) "
        "| reached within 0.1 m (turns) | lost control (turns) |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summary:
        lines.append(
            f"| {s['vehicle']} | {1e3 * s['u0_m']:.3f} | {s['controller'].upper()} | {s['turns']} "
            f"| {s['mean_drift_m']:.2f} | {s['max_drift_m']:.2f} | {s['drifts_less_on']} | {s['reached']} "
            f"| {s['lost_control']} |"
        )
    counts = less_drift_counts(rows)
    n_turns = len(result.turns)
    if "mim" in {r["controller"] for r in rows} and len({r["controller"] for r in rows}) > 1:
        compared = compared_turns(rows)
        parts = [
            f"on {counts.get((v, 'mim'), 0)} of the {compared[v]} turns (of {n_turns}) that both flew without losing "
            f"control {_VEHICLE_TEXT[v]}"
            for v in VEHICLES
            if v in compared
        ]
        lines += ["", f"MIM drifts less than SCFM {', and '.join(parts)}."]
    z = result.zero
    nominal = ", ".join(f"{c.upper()} {math.degrees(b):.2f}°" for c, b in result.nominal_biases.items())
    moved = ", ".join(f"{c.upper()} {math.degrees(b):.2f}°" for c, b in z.biases.items())
    lines += [
        "",
        f"Hover stroke bias β_φ (mean filtered bias over the last {HOVER_WINDOW_S:g} s of a {HOVER_FLIGHT_S:g} s hover): "
        f"nominal vehicle (u0 = {1e3 * result.nominal_u0_m:.3f} mm) {nominal}; "
        f"CoM moved to u0 = {1e3 * z.u0_m:.3f} mm {moved} (their mean {math.degrees(z.mean_bias):+.4f}°, "
        f"root find to within {BIAS_TOL_DEG:g}° in {z.evaluations} evaluations).",
        "",
        "Lateral drift (m) per turn: the largest distance from the straight line between the start and the target, "
        "steering as the thesis has it (no roll loop); the summary's mean and max are over every turn, a flight that "
        "lost control up to where it ended.",
        "",
    ]
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    vehicles = [v for v in VEHICLES if any(r["vehicle"] == v for r in rows)]
    cols = [(v, c) for v in vehicles for c in controllers]
    lines += [
        "| side | distance (m) | bearing (°) | " + " | ".join(f"{c.upper()}, {v}" for v, c in cols) + " |",
        "|---|---:|---:|" + "---:|" * len(cols),
    ]
    at = {(*_key(r), r["controller"]): r for r in rows}
    for t in result.turns:
        cells = []
        for v, c in cols:
            r = at.get((v, t.side, t.distance_m, t.bearing_deg, c))
            cells.append("—" if r is None else f"{r['drift_m']:.2f}" + (" (lost)" if r["lost_control"] else ""))
        lines.append(f"| {t.side} | {t.distance_m:g} | {t.bearing_deg:g} | " + " | ".join(cells) + " |")
    t0 = result.turns[0]
    lines += [
        "",
        f"Each turn: hover {t0.hover_s:g} s, the move in {t0.move_s / t0.distance_m:g} s per metre, the hold at the "
        f"target for {t0.hold_s / t0.distance_m:g} s per metre (at the defaults, the built-in `turn` is the 2 m, 90°, "
        "left one); left is world +Y.",
    ]
    return "\n".join(lines) + "\n"
