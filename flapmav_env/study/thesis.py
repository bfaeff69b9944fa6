"""The thesis's figures beside the model's: a check of the physics, never a target.

The thesis's values are read from a figures file (:data:`FIGURES`, ``thesis_figures.md``
beside this module, is the shipped one: a Markdown table with the columns ``id``, ``figure``, ``conditions``,
``thesis value`` and ``where``); nothing of them is in this code. For each id it knows,
:func:`compare` computes the model's value under the conditions the file states, in the
unit of the thesis's value, and the difference. An id it does not know is reported as not
computed, never as a number.

:func:`hover_regime` measures where the wing works in hover (k_rot = k_op, psi0 = 0, the
nominal stroke, body fixed): its pitch amplitude, the range of its angle of attack, and its
figure of merit, the ideal induced power of the hovering vehicle over its stroke power.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs.config import Params
from .flight import (
    CONTROLLERS,
    PHASE_MANEUVER,
    PITCH_READINGS,
    Flight,
    fly,
    phase_energy,
    phase_row,
    pitch_reading_cells,
    pitch_reading_rows,
    reference_phases,
)
from .wing_cycle import wing_cycle

#: The thesis's figures that the project compares with, shipped with the package.
FIGURES = Path(__file__).with_name("thesis_figures.md")

COLUMNS = ("id", "figure", "where", "thesis", "model", "unit", "difference_pct", "note")


@dataclass(frozen=True)
class Figure:
    """One row of the figures file."""

    id: str
    figure: str
    conditions: str
    value: float
    unit: str
    approximate: bool
    where: str


_NUMBER = re.compile(r"(?P<about>about\s+)?(?P<sign>[±∓+-])?(?P<x>\d+(?:\.\d+)?(?:e-?\d+)?)\s*(?P<unit>[^\s(]+)?")


def read_figures(path: Path = FIGURES) -> list[Figure]:
    """The figures of a figures file: the rows of its table whose ``thesis value`` cell
    starts with a number (with an optional "about" and sign), and its unit."""
    figures = []
    for line in path.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or cells[0] in ("id", "") or set(cells[0]) <= {"-"}:
            continue
        m = _NUMBER.match(cells[3])
        if m is None:
            raise ValueError(f"{path}: the thesis value {cells[3]!r} of {cells[0]!r} does not start with a number")
        figures.append(
            Figure(cells[0], cells[1], cells[2], float(m["x"]), m["unit"] or "1", bool(m["about"]), cells[4])
        )
    if not figures:
        raise ValueError(f"{path} holds no table of figures (columns id | figure | conditions | thesis value | where)")
    return figures


def _bw(newtons: float, p: Params) -> float:
    return newtons / p.weight_N


#: The flights and their parts over which the thesis's §6.4 states the extra power of an
#: active pitch actuator reproducing controller 2's (SCFM's) pitch profiles: the hover, the
#: take-off (the climb of ``takeoff-descent``, from its reference) and forward flight at
#: 10 m/s (the part of ``forward`` where the reference holds its top speed, to 0.1 %).
ACTIVE_PITCH = {
    "active_pitch_hover": ("hover", "the whole flight"),
    "active_pitch_takeoff": ("takeoff-descent", "the climb"),
    "active_pitch_forward": ("forward", "at the top speed"),
}


def active_pitch_part(flight: Flight) -> tuple[float, float]:
    """The part of ``flight`` (start and end, s) that :data:`ACTIVE_PITCH` names for its
    maneuver, from the maneuver's reference (every 1 ms), never from the flown path."""
    duration = float(flight.summary["duration_s"])
    if flight.maneuver == "hover":
        return 0.0, duration
    t = np.arange(0.0, duration + 5e-4, 1e-3)
    ref, _ = _core.maneuver_reference(flight.maneuver, t)
    if flight.maneuver == "takeoff-descent":
        b = reference_phases(t, ref["z_m"])
        return b["climb_start_s"], b["climb_end_s"]
    if flight.maneuver == "forward":
        speed = np.hypot(ref["vx_mps"], ref["vz_mps"])
        return float(t[np.flatnonzero(speed >= 0.999 * speed.max())[0]]), duration
    raise ValueError(f"maneuver = {flight.maneuver!r}: the active-pitch parts are of {sorted(ACTIVE_PITCH)}")


def active_pitch_power(flight: Flight) -> float:
    """E_psi's mean power (W, MODEL.md §4) over the part of ``flight`` of
    :func:`active_pitch_part`, from the history's cumulative ``energy_pitch_J`` (with the
    flight's end appended)."""
    start, end = active_pitch_part(flight)
    h, s = flight.history, flight.summary
    t, e = h["t_s"], h["energy_pitch_J"]
    if s["duration_s"] > t[-1]:
        t, e = np.append(t, s["duration_s"]), np.append(e, s["energy_pitch_J"])
    spent = phase_energy(t, e, start, end)
    if spent is None:
        raise ValueError(f"the {flight.controller} flight of {flight.maneuver} lost control before {end} s")
    return spent[1]


def _scfm_active_pitch(maneuver: str) -> Callable[[Params], float]:
    return lambda p: active_pitch_power(fly("scfm", maneuver, params=p))


# What the model gives for each id, under the stated conditions, in the thesis's unit.
# Signs follow the thesis's wording: "thrust_psi15" is the forward thrust at psi0 = -15 deg
# (the same magnitude, backward, at +15 deg).
_MODEL: dict[str, tuple[str, Callable[[Params], float]]] = {
    "lift_kstar": ("bw", lambda p: _bw(_core.stroke_average(1.5e-3, params=p).lift_N, p)),
    "kstar": ("N·m/rad", lambda p: _core.trim(p).k_peak),
    "k_op": ("N·m/rad", lambda p: _core.trim(p).k_op),
    "thrust_psi15": (
        "bw",
        lambda p: _bw(_core.stroke_average(_core.trim(p).k_op, math.radians(-15), params=p).thrust_N, p),
    ),
    # Fig. 5.4: k* = 1.5e-3 N·m/rad; lift is even in psi0, thrust odd (forward at psi0 < 0).
    "lift_psi20": ("bw", lambda p: _bw(_core.stroke_average(1.5e-3, math.radians(20), params=p).lift_N, p)),
    "thrust_psi20": ("bw", lambda p: _bw(_core.stroke_average(1.5e-3, math.radians(-20), params=p).thrust_N, p)),
    "split_thrust": ("bw", lambda p: _bw(_core.stroke_average(_core.trim(p).k_op, split=0.4, params=p).thrust_N, p)),
    "hover_power_mim": ("W", lambda p: fly("mim", "hover", params=p).summary["mean_power_W"]),
    **{name: ("W", _scfm_active_pitch(maneuver)) for name, (maneuver, _) in ACTIVE_PITCH.items()},
    "hover_power_scfm": ("W", lambda p: fly("scfm", "hover", params=p).summary["mean_power_W"]),
}


def compare(figures: list[Figure], params: Params | None = None) -> list[dict[str, Any]]:
    """One row per figure: the thesis's value, the model's and their difference (%)."""
    p = params or Params()
    rows = []
    for f in figures:
        row: dict[str, Any] = {"id": f.id, "figure": f.figure, "where": f.where, "thesis": f.value, "unit": f.unit}
        if f.id not in _MODEL:
            rows.append({**row, "model": None, "difference_pct": None, "note": "not computed: unknown id"})
            continue
        unit, model = _MODEL[f.id]
        if unit != f.unit:
            raise ValueError(f"figure {f.id!r}: the file gives {f.unit!r}, the model computes {unit!r}")
        value = model(p)
        note = "the thesis gives an approximate value" if f.approximate else ""
        rows.append({**row, "model": value, "difference_pct": 100 * (value / f.value - 1), "note": note})
    return rows


def hover_regime(params: Params | None = None) -> dict[str, float]:
    """The wing's operating regime in hover (k_op, psi0 = 0, nominal stroke, body fixed).

    The figure of merit is P_ideal / P_stroke, with P_ideal = W^(3/2) / sqrt(2 rho A) the
    ideal induced power of an actuator disk carrying the weight W, and A = 2 A0 R_w^2 the
    area that both wings sweep (each a sector of angle 2 A0 and radius R_w), as is usual for
    flapping wings; P_stroke is the stroke power of both wings (MODEL.md §4).
    """
    p = params or Params()
    a = _core.stroke_average(_core.trim(p).k_op, params=p)
    swept = 2 * p.stroke_amplitude * p.wing_span**2
    ideal = p.weight_N**1.5 / math.sqrt(2 * p.rho * swept)
    return {
        "pitch_amplitude_deg": math.degrees(0.5 * (a.pitch_max - a.pitch_min)),
        "alpha_min_deg": math.degrees(a.alpha_min),
        "alpha_max_deg": math.degrees(a.alpha_max),
        "stroke_power_W": 2 * a.stroke_power_W,
        "ideal_power_W": ideal,
        "figure_of_merit": ideal / (2 * a.stroke_power_W),
    }


#: The columns of ``active_pitch_readings.csv``.
ACTIVE_PITCH_READING_COLUMNS = ("id", "maneuver", "thesis_W", *(f"{k[:-2]}_W" for k, _ in PITCH_READINGS))


def active_pitch_readings(figures: list[Figure], params: Params | None = None) -> list[dict[str, Any]]:
    """For each active-pitch figure of ``figures`` (:data:`ACTIVE_PITCH`), the thesis's value
    beside the mean power over SCFM's whole flight of every reading of the active-pitch
    energy (:data:`flapmav_env.study.flight.PITCH_READINGS`): the core integrates them per
    flight, not per part, so a row's readings are of the whole maneuver."""
    rows = []
    for f in figures:
        if f.id not in ACTIVE_PITCH:
            continue
        flight = fly("scfm", ACTIVE_PITCH[f.id][0], params=params)
        powers = pitch_reading_rows([flight])
        if not powers:
            raise ValueError(f"figure {f.id!r}: SCFM's {flight.maneuver} flight lost control")
        row: dict[str, Any] = {"id": f.id, "maneuver": flight.maneuver, "thesis_W": f.value}
        row.update({k: v for k, v in powers[0].items() if k.endswith("_W")})
        rows.append(row)
    return rows


def active_pitch_markdown(rows: list[dict[str, Any]], regime: dict[str, float]) -> str:
    """The readings against the thesis's values, and the pitch amplitude at which E_psi's
    own reading would give the thesis's hover figure: at a fixed stiffness and stroke the
    spring's work per cycle goes with the square of the pitch amplitude."""
    names = [name for _, name in PITCH_READINGS]
    lines = [
        "| figure | maneuver | thesis (W) | " + " | ".join(f"{n} (W)" for n in names) + " |",
        "|---|---|---:|" + "---:|" * len(names),
    ]
    for r in rows:
        lines.append(f"| {r['id']} | {r['maneuver']} | {r['thesis_W']:.4f} | {pitch_reading_cells(r)} |")
    lines.append("")
    for r in rows:
        best = max((k for k, _ in PITCH_READINGS), key=lambda k: r[f"{k[:-2]}_W"])
        lines.append(
            f"- {r['id']}: the thesis's value is {r['thesis_W'] / r['spring_W']:.1f} times E_ψ's reading and "
            f"{r['thesis_W'] / r[f'{best[:-2]}_W']:.1f} times the largest ({dict(PITCH_READINGS)[best]})."
        )
    hover = next((r for r in rows if r["id"] == "active_pitch_hover"), None)
    if hover is not None and hover["spring_W"] > 0:
        need = regime["pitch_amplitude_deg"] * math.sqrt(hover["thesis_W"] / hover["spring_W"])
        lines.append(
            f"- E_ψ's reading would reach the thesis's hover figure at a pitch amplitude of about {need:.0f}° "
            f"(the model's wing pitches {regime['pitch_amplitude_deg']:.1f}° at k_op in hover), at the same stiffness."
        )
    lines += [
        "",
        "Mean powers of SCFM's whole flight, both wings (`flapmav bench`'s `active_pitch_readings.md` has every flight). "
        "The comparison table's active-pitch rows take E_ψ over the part the thesis names (the climb of the take-off, "
        "forward flight at its top speed), from the reference.",
    ]
    return "\n".join(lines) + "\n"


def phase_powers(params: Params | None = None) -> list[dict[str, Any]]:
    """Per controller, the mean power during the climb and during the descent of
    ``takeoff-descent`` (thesis §6.3.5; :func:`flapmav_env.study.flight.phase_row`)."""
    return [phase_row(fly(c, PHASE_MANEUVER, params=params)) for c in CONTROLLERS]


def _power(x: float | None) -> str:
    return "n/a (lost control)" if x is None else f"{x:.3f}"


def markdown(rows: list[dict[str, Any]], regime: dict[str, float], phases: list[dict[str, Any]] | None = None) -> str:
    """The comparison, the hover regime and (if given) the phase-wise powers, as Markdown."""
    lines = [
        "| figure | where | thesis | model | unit | difference | note |",
        "|---|---|---:|---:|---|---:|---|",
    ]
    for r in rows:
        model = "not computed" if r["model"] is None else f"{r['model']:.4g}"
        diff = "" if r["difference_pct"] is None else f"{r['difference_pct']:+.1f} %"
        lines.append(
            f"| {r['figure']} (`{r['id']}`) | {r['where']} | {r['thesis']:.4g} | {model} | {r['unit']} | {diff} | {r['note']} |"
        )
    lines += [
        "",
        "| hover regime (k_op, ψ0 = 0, body fixed) | model |",
        "|---|---:|",
        f"| pitch amplitude | {regime['pitch_amplitude_deg']:.1f}° |",
        f"| angle of attack | {regime['alpha_min_deg']:.1f}° to {regime['alpha_max_deg']:.1f}° |",
        f"| stroke power, both wings | {regime['stroke_power_W']:.3f} W |",
        f"| ideal induced power (actuator disk over the swept area) | {regime['ideal_power_W']:.4f} W |",
        f"| figure of merit | {regime['figure_of_merit']:.3f} |",
    ]
    if phases:
        lines += [
            "",
            "### Phase-wise powers of the take-off and descent",
            "",
            "The thesis gives the mean power during the climb and during the descent (§6.3.5); its figures file "
            "quotes no value of them, so these are the model's alone (phases from the reference of "
            f"`{PHASE_MANEUVER}`, E_IM over each, MODEL.md §4; the same table as `flapmav bench`'s `takeoff_phases.md`).",
            "",
            "| controller | climb (s) | climb mean power (W) | descent (s) | descent mean power (W) | whole maneuver (W) |",
            "|---|---|---:|---|---:|---:|",
        ]
        for r in phases:
            lines.append(
                f"| {r['controller'].upper()} | {r['climb_start_s']:.3f} to {r['climb_end_s']:.3f} "
                f"| {_power(r['climb_mean_power_W'])} | {r['descent_start_s']:.3f} to {r['descent_end_s']:.3f} "
                f"| {_power(r['descent_mean_power_W'])} | {r['maneuver_mean_power_W']:.3f} |"
            )
    return "\n".join(lines) + "\n"


#: The stiffness of the thesis's Fig. 5.2 and 5.4 (N·m/rad).
K_STAR = 1.5e-3
#: The equilibrium angle of Fig. 5.4 (deg).
PSI20_DEG = 20.0
#: A reading matches a thesis figure within this relative difference: the band within which
#: the model meets the thesis's other force figures (thesis_comparison.md).
MATCH_RTOL = 0.055

PSI20_COLUMNS = (
    "reading",
    "lift_plus_bw",
    "lift_minus_bw",
    "thrust_minus_bw",
    "thrust_plus_bw",
    "lift_difference_pct",
    "thrust_difference_pct",
    "matches",
)


def psi0_of_thrust(thrust_bw: float, params: Params | None = None, k_rot: float = K_STAR) -> float:
    """The psi0 (rad, in [-psi0_max, 0]) at which the model's mean forward thrust per wing at
    ``k_rot`` is ``thrust_bw``, by bisection (thrust grows as psi0 falls below 0, MODEL.md §5)."""
    p = params or Params()
    lo, hi = -p.psi0_max, 0.0

    def thrust(psi0: float) -> float:
        return _bw(_core.stroke_average(k_rot, psi0, params=p).thrust_N, p)

    if not thrust(hi) <= thrust_bw <= thrust(lo):
        raise ValueError(
            f"thrust_bw = {thrust_bw} is outside the thrust range [0, {thrust(lo):.4g}] bw at k_rot = {k_rot}"
        )
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if thrust(mid) > thrust_bw else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class _Means:
    """Mean lift and thrust (N) of several cycles, read like a stroke average."""

    lift_N: float
    thrust_N: float


def _psi20_setups(p: Params, thrust_bw: float) -> list[tuple[str, Callable[[float], Any]]]:
    """The candidate readings of Fig. 5.4: (name, the stroke average at a psi0 in rad)."""
    trim = _core.trim(p)
    scale = psi0_of_thrust(thrust_bw, p) / -math.radians(PSI20_DEG)

    def held(k: float, q: Params) -> Callable[[float], Any]:
        return lambda psi0: _core.stroke_average(k, psi0, params=q)

    def through_filter(psi0: float) -> Any:
        # Six cycles through the impedance filter (MODEL.md §2.4), their mean: one row per cycle.
        r = _core.cycle_response(K_STAR, psi0, cycles=6, filter=True, moving=False, params=p)
        return _Means(float(r["lift_N"].mean()), float(r["thrust_N"].mean()))

    def in_plane(psi0: float) -> _Means:
        # The stroke-tangential force -s F_D (MODEL.md §2.3) in place of its projection F_X.
        c = wing_cycle(K_STAR, psi0, params=p)
        return _Means(c.mean("lift_N"), c.mean("tangential_N"))

    return [
        ("the model: one cycle after warm-up, k* = 1.5e-3, c_rot = 0.4π", held(K_STAR, p)),
        ("the first cycle from rest (no warm-up)", held(K_STAR, p.replace(warmup_cycles=0))),
        ("the mean of six cycles through the impedance filter", through_filter),
        ("translational force only (c_rot = 0)", held(K_STAR, p.replace(c_rot=0.0))),
        ("thin-airfoil rotational force (c_rot = π/2)", held(K_STAR, p.replace(c_rot=math.pi / 2))),
        ("no pitch damping (b_psi = 0)", held(K_STAR, p.replace(b_psi=0.0))),
        (f"at the lift peak, k_rot = {trim.k_peak:.3g}", held(trim.k_peak, p)),
        (f"at k_op = {trim.k_op:.3g}", held(trim.k_op, p)),
        ("the in-plane force along the stroke, not projected on x (wing_cycle)", in_plane),
        (
            f"ψ0 rescaled so that the thrust matches: ±20° read as ±{PSI20_DEG * scale:.2f}°",
            lambda psi0: _core.stroke_average(K_STAR, psi0 * scale, params=p),
        ),
    ]


def psi20_readings(figures: list[Figure], params: Params | None = None) -> list[dict[str, Any]]:
    """Candidate readings of the thesis's Fig. 5.4 (mean lift and thrust per wing at
    psi0 = ±20°, k* = 1.5e-3 N·m/rad, one wing, body fixed, hover airflow): each reading's
    lift at +20° and -20° and thrust at -20° (forward) and +20°, beside the thesis's
    ``lift_psi20`` and ``thrust_psi20`` of ``figures``. A reading matches where both its
    lift and its forward thrust are within ``MATCH_RTOL`` of the thesis's. Body fixed, the
    stroke plane, the body frame and the world frame coincide, so "thrust" is F_X of
    MODEL.md §2.3 in all three."""
    by = {f.id: f for f in figures}
    missing = {"lift_psi20", "thrust_psi20"} - set(by)
    if missing:
        raise ValueError(f"the figures file lacks {sorted(missing)}, the thesis's Fig. 5.4 values")
    p = params or Params()
    lift_t, thrust_t = by["lift_psi20"].value, by["thrust_psi20"].value
    psi = math.radians(PSI20_DEG)
    rows = []
    for name, average in _psi20_setups(p, thrust_t):
        plus, minus = average(psi), average(-psi)
        row: dict[str, Any] = {
            "reading": name,
            "lift_plus_bw": _bw(plus.lift_N, p),
            "lift_minus_bw": _bw(minus.lift_N, p),
            "thrust_minus_bw": _bw(minus.thrust_N, p),
            "thrust_plus_bw": _bw(plus.thrust_N, p),
        }
        row["lift_difference_pct"] = 100 * (row["lift_plus_bw"] / lift_t - 1)
        row["thrust_difference_pct"] = 100 * (row["thrust_minus_bw"] / thrust_t - 1)
        row["matches"] = bool(
            abs(row["lift_difference_pct"]) <= 100 * MATCH_RTOL
            and abs(row["thrust_difference_pct"]) <= 100 * MATCH_RTOL
        )
        rows.append(row)
    return rows


def thrust_swing(params: Params | None = None) -> dict[str, float]:
    """How the mean thrust at k*, psi0 = -20° comes about (:func:`wing_cycle`): the cycle
    means of F_X and of |F_X| and the largest |F_X|, in bw. The mean is what is left of a
    force that swings forward in one half-stroke and backward in the other."""
    p = params or Params()
    c = wing_cycle(K_STAR, -math.radians(PSI20_DEG), params=p)
    t = c.t_s
    return {
        "mean_bw": c.mean("thrust_N") / p.weight_N,
        "mean_abs_bw": float(np.trapezoid(np.abs(c.thrust_N), t) / (t[-1] - t[0])) / p.weight_N,
        "peak_bw": float(np.abs(c.thrust_N).max()) / p.weight_N,
    }


def psi20_markdown(rows: list[dict[str, Any]], figures: list[Figure], swing: dict[str, float] | None = None) -> str:
    """The readings of Fig. 5.4 as Markdown, with the thrust's swing over the cycle if given."""
    by = {f.id: f for f in figures}
    lines = [
        f"Thesis, Fig. 5.4 (k_rot = 1.5e-3 N·m/rad, ψ0 = ±20°, one wing, body fixed): lift {by['lift_psi20'].value:g} bw, "
        f"thrust ∓{by['thrust_psi20'].value:g} bw per wing. A reading matches if both are within "
        f"{100 * MATCH_RTOL:g} % of the thesis.",
        "",
        "| reading | lift at +20° (bw) | lift at −20° (bw) | thrust at −20° (bw) | thrust at +20° (bw) "
        "| lift vs thesis | thrust vs thesis | matches |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['reading']} | {r['lift_plus_bw']:.4f} | {r['lift_minus_bw']:.4f} | {r['thrust_minus_bw']:+.4f} "
            f"| {r['thrust_plus_bw']:+.4f} | {r['lift_difference_pct']:+.1f} % | {r['thrust_difference_pct']:+.1f} % "
            f"| {'yes' if r['matches'] else 'no'} |"
        )
    lines += [
        "",
        "Body fixed, the stroke plane is horizontal: the stroke-plane, body and world frames coincide, and the wing is "
        "one element at its centre of pressure (MODEL.md §2.3), so neither the frame of the thrust nor the CoP "
        "component changes it; the in-plane reading takes the force along the stroke without its projection on x. Lift is even in ψ0 and thrust odd (mirror symmetry of the hover airflow), so the "
        "sign convention of ψ0 changes no magnitude either. Without pitch damping only the rotational force damps the "
        "start transient, so that reading is not quite periodic after the warm-up; the first cycle from rest is not mirror symmetric, as the cycle "
        "starts at the front of the stroke with the wing at ψ0.",
    ]
    if swing:
        lines += [
            "",
            f"Over the cycle at ψ0 = −20° the forward thrust swings to ±{swing['peak_bw']:.2f} bw; its mean "
            f"{swing['mean_bw']:+.4f} bw is {100 * swing['mean_bw'] / swing['mean_abs_bw']:.1f} % of the mean of its "
            f"magnitude, {swing['mean_abs_bw']:.3f} bw, so a change of one half-stroke's thrust by 1 % of that mean "
            f"magnitude ({0.01 * swing['mean_abs_bw']:.3f} bw) moves the mean thrust by "
            f"{swing['mean_abs_bw'] / swing['mean_bw']:.1f} % (`psi20_cycle.png`).",
        ]
    return "\n".join(lines) + "\n"
