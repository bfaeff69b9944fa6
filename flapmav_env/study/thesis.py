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

from .. import _core
from ..envs.config import Params
from .flight import fly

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
    "split_thrust": ("bw", lambda p: _bw(_core.stroke_average(_core.trim(p).k_op, split=0.4, params=p).thrust_N, p)),
    "hover_power_mim": ("W", lambda p: fly("mim", "hover", params=p).summary["mean_power_W"]),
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


def markdown(rows: list[dict[str, Any]], regime: dict[str, float]) -> str:
    """The comparison and the hover regime, as Markdown."""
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
    return "\n".join(lines) + "\n"
