"""``flapmav bench``: every maneuver of MODEL.md §7 with both baselines, energy tables and plots.

Writes into the output folder:

- ``energy_per_maneuver.csv`` and ``energy_per_maneuver.md``: per maneuver and controller,
  energy, mean power, RMS and maximum tracking error, and lost control;
- ``energy_per_maneuver.png``: the energies side by side;
- ``plots/<maneuver>_<controller>.png``: the thesis's panels for each run.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from . import _core
from .flight import CONTROLLERS, MANEUVERS, Flight, fly
from .tables import write_csv

COLUMNS = (
    "maneuver",
    "controller",
    "energy_J",
    "mean_power_W",
    "duration_s",
    "rms_error_m",
    "max_error_m",
    "lost_control",
    "lost_control_reason",
)


def fly_all(
    *,
    params: _core.Params | None = None,
    gains: str | Path | None = None,
    maneuvers: tuple[str, ...] = MANEUVERS,
    progress: bool = True,
    workers: int | None = None,
) -> list[Flight]:
    """Flies every maneuver with both controllers, in parallel threads (the flights release
    the GIL), in the order maneuver by maneuver, MIM then SCFM."""
    from tqdm import tqdm

    jobs = [(m, c) for m in maneuvers for c in CONTROLLERS]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    with ThreadPoolExecutor(workers) as pool, tqdm(total=len(jobs), desc="bench", unit="flight", disable=not progress) as bar:
        futures = [pool.submit(fly, c, m, params=params, gains=gains) for m, c in jobs]
        flights = []
        for f in futures:
            flights.append(f.result())
            bar.update()
    return flights


def table_rows(flights: list[Flight]) -> list[dict[str, Any]]:
    """One table row per flight."""
    return [{k: f.report()[k] for k in COLUMNS} for f in flights]


def run_bench(
    out_dir: Path,
    *,
    params: _core.Params | None = None,
    gains: str | Path | None = None,
    maneuvers: tuple[str, ...] = MANEUVERS,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Flies the benchmark and writes its tables and plots into ``out_dir``; returns the rows."""
    from .plots import plot_energy_bars

    out_dir.mkdir(parents=True, exist_ok=True)
    flights = fly_all(params=params, gains=gains, maneuvers=maneuvers, progress=progress)
    for flight in flights:
        flight.plot(out_dir / "plots" / f"{flight.maneuver}_{flight.controller}.png")
    rows = table_rows(flights)
    write_csv(out_dir / "energy_per_maneuver.csv", rows, COLUMNS)
    (out_dir / "energy_per_maneuver.md").write_text(markdown_table(rows))
    plot_energy_bars(rows, out_dir / "energy_per_maneuver.png")
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The per-run table, then MIM against SCFM side by side."""
    lines = [
        "| maneuver | controller | energy (J) | mean power (W) | RMS error (m) | max error (m) | lost control |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lost = f"yes: {r['lost_control_reason']}" if r["lost_control"] else "no"
        lines.append(
            f"| {r['maneuver']} | {r['controller'].upper()} | {r['energy_J']:.3f} | {r['mean_power_W']:.3f} "
            f"| {r['rms_error_m']:.4f} | {r['max_error_m']:.4f} | {lost} |"
        )
    lines += ["", "| maneuver | E MIM (J) | E SCFM (J) | MIM saves |", "|---|---:|---:|---:|"]
    for m in dict.fromkeys(r["maneuver"] for r in rows):
        by = {r["controller"]: r for r in rows if r["maneuver"] == m}
        if {"mim", "scfm"} <= set(by):
            e_mim, e_scfm = by["mim"]["energy_J"], by["scfm"]["energy_J"]
            saving = f"{(1 - e_mim / e_scfm) * 100:+.1f} %" if e_scfm > 0 and math.isfinite(e_mim) else "n/a"
            lines.append(f"| {m} | {e_mim:.3f} | {e_scfm:.3f} | {saving} |")
    return "\n".join(lines) + "\n"
