"""``flapmav thesis``: the thesis's figures beside the model's (:mod:`flapmav_env.study.thesis`),
written as ``thesis_comparison.csv`` and ``thesis_comparison.md`` (with the phase-wise powers
of the take-off and descent), and the candidate readings of the thesis's Fig. 5.4 (psi0 =
±20° at k*) as ``psi20_readings.csv`` and ``psi20_readings.md``, with ``psi20_cycle.png``: one
wing over one cycle at k* for psi0 = 0, +20° and -20° (:mod:`flapmav_env.study.wing_cycle`),
and the readings of the active-pitch energy against the thesis's §6.4 figures
(``active_pitch_readings.csv`` and ``.md``)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..envs.config import Params
from ..plots.thesis import plot_wing_cycles
from ..study.tables import write_csv, write_versions
from ..study.thesis import (
    ACTIVE_PITCH,
    ACTIVE_PITCH_READING_COLUMNS,
    COLUMNS,
    FIGURES,
    K_STAR,
    PSI20_COLUMNS,
    PSI20_DEG,
    active_pitch_markdown,
    active_pitch_readings,
    compare,
    hover_regime,
    markdown,
    phase_powers,
    psi20_markdown,
    psi20_readings,
    read_figures,
    thrust_swing,
)
from ..study.wing_cycle import wing_cycle
from .common import load_params


def cmd_thesis(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    figures = read_figures(Path(args.figures) if args.figures else FIGURES)
    rows = compare(figures, params)
    out = Path(args.out)
    write_csv(out / "thesis_comparison.csv", rows, COLUMNS)
    (out / "thesis_comparison.md").write_text(markdown(rows, hover_regime(params), phase_powers(params)))
    written = "thesis_comparison.csv, .md"
    if {"lift_psi20", "thrust_psi20"} <= {f.id for f in figures}:
        readings = psi20_readings(figures, params)
        write_csv(out / "psi20_readings.csv", readings, PSI20_COLUMNS)
        (out / "psi20_readings.md").write_text(psi20_markdown(readings, figures, thrust_swing(params)))
        p = params if params is not None else Params()
        cycles = {f"ψ0 = {d:+g}°": wing_cycle(K_STAR, math.radians(d), params=p) for d in (0.0, PSI20_DEG, -PSI20_DEG)}
        plot_wing_cycles(
            cycles, p.weight_N, out / "psi20_cycle.png", f"one wing, body fixed, k_rot = {K_STAR:g} N·m/rad"
        )
        written += ", psi20_readings.csv, .md, psi20_cycle.png"
    if set(ACTIVE_PITCH) & {f.id for f in figures}:
        pitch = active_pitch_readings(figures, params)
        write_csv(out / "active_pitch_readings.csv", pitch, ACTIVE_PITCH_READING_COLUMNS)
        (out / "active_pitch_readings.md").write_text(active_pitch_markdown(pitch, hover_regime(params)))
        written += ", active_pitch_readings.csv, .md"
    write_versions(out)
    print((out / "thesis_comparison.md").read_text(), end="")
    print(f"wrote {out}/{written} and versions.json")
