"""``flapmav fly`` and ``flapmav bench``: flights of the baseline controllers (MODEL.md §6,
§7), flown by :mod:`flapmav_env.study.flight` and drawn by :mod:`flapmav_env.plots.flight` and
:mod:`flapmav_env.plots.bench`.

``flapmav bench`` flies every maneuver of MODEL.md §7 with both baselines and writes into
the output folder:

- ``energy_per_maneuver.csv`` and ``energy_per_maneuver.md``: per maneuver and controller,
  energy, mean power, RMS and maximum tracking error, and lost control;
- ``energy_per_maneuver.png``: the energies side by side;
- ``plots/<maneuver>_<controller>.png``: the thesis's panels for each run;
- ``turn.csv`` and ``turn.md``: the turn's lateral drift, time to reach and energy, for
  both controllers as the thesis has them, and for MIM with its roll loop
  (:data:`flapmav_env.study.flight.ROLL_LOOP`);
- ``fast_flight.csv`` and ``fast_flight.md``: the forward flight under the default hover
  airflow and under ``airflow = "relative"`` (MODEL.md §3.4): top speed and energy;
- ``active_pitch.csv`` and ``active_pitch.md``: per maneuver, the energy SCFM would spend
  with an active pitch actuator in place of its springs (E_psi, MODEL.md §4), beside MIM's;
- ``active_pitch_readings.csv`` and ``.md``: per flight, the mean power of every reading of
  that actuator's power (:data:`flapmav_env.study.flight.PITCH_READINGS`).
- ``takeoff_phases.csv`` and ``takeoff_phases.md``: the mean power of each controller during
  the climb and during the descent of ``takeoff-descent`` (phases from the reference,
  :func:`flapmav_env.study.flight.reference_phases`), beside the whole maneuver's.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from .. import _core
from ..envs.render import history_frames, video
from ..plots.bench import plot_energy_bars
from ..plots.flight import plot_flight
from ..study.flight import (
    ACTIVE_PITCH_COLUMNS,
    CONTROLLERS,
    FAST_COLUMNS,
    MANEUVERS,
    PHASE_COLUMNS,
    PHASE_MANEUVER,
    PITCH_READING_COLUMNS,
    TABLE_COLUMNS,
    TURN_COLUMNS,
    active_pitch_markdown,
    active_pitch_rows,
    fast_flight_row,
    fast_markdown,
    fly,
    fly_all,
    markdown_table,
    phase_row,
    phases_markdown,
    pitch_reading_markdown,
    pitch_reading_rows,
    table_rows,
    turn_markdown,
    turn_row,
    with_roll_loop,
)
from ..study.tables import write_csv, write_versions
from .common import load_params, print_result


def cmd_fly(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    flight = fly(args.controller, args.maneuver, duration_s=args.duration, params=params, gains=args.gains)
    if args.csv:
        flight.write_csv(args.csv)
    if args.plot:
        plot_flight(flight, args.plot)
    if args.video:
        # One frame per stroke cycle, in real time.
        p = params if params is not None else _core.Params()
        args.video.parent.mkdir(parents=True, exist_ok=True)
        video(history_frames(flight.history, p), str(args.video), fps=p.stroke_omega / (2 * math.pi))
    print_result(flight.report(), args.json)


def run_bench(
    out_dir: Path,
    *,
    params: _core.Params | None = None,
    gains: str | Path | None = None,
    maneuvers: tuple[str, ...] = MANEUVERS,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Flies the benchmark and writes its tables and plots into ``out_dir``; returns the rows."""
    out_dir.mkdir(parents=True, exist_ok=True)
    flights = fly_all(params=params, gains=gains, maneuvers=maneuvers, progress=progress)
    for flight in flights:
        plot_flight(flight, out_dir / "plots" / f"{flight.maneuver}_{flight.controller}.png")
    rows = table_rows(flights)
    write_csv(out_dir / "energy_per_maneuver.csv", rows, TABLE_COLUMNS)
    (out_dir / "energy_per_maneuver.md").write_text(markdown_table(rows))
    plot_energy_bars(rows, out_dir / "energy_per_maneuver.png")
    pitch = active_pitch_rows(flights)
    write_csv(out_dir / "active_pitch.csv", pitch, ACTIVE_PITCH_COLUMNS)
    (out_dir / "active_pitch.md").write_text(active_pitch_markdown(pitch))
    readings = pitch_reading_rows(flights)
    write_csv(out_dir / "active_pitch_readings.csv", readings, PITCH_READING_COLUMNS)
    (out_dir / "active_pitch_readings.md").write_text(pitch_reading_markdown(readings))
    if PHASE_MANEUVER in maneuvers:
        phases = [phase_row(f) for f in flights if f.maneuver == PHASE_MANEUVER]
        write_csv(out_dir / "takeoff_phases.csv", phases, PHASE_COLUMNS)
        (out_dir / "takeoff_phases.md").write_text(phases_markdown(phases))
    if "turn" in maneuvers:
        turns = [turn_row(f) for f in flights if f.maneuver == "turn"]
        looped = fly("mim", "turn", params=params, gains=with_roll_loop(gains))
        turns.insert(1, turn_row(looped, "thesis + roll loop"))
        write_csv(out_dir / "turn.csv", turns, TURN_COLUMNS)
        (out_dir / "turn.md").write_text(turn_markdown(turns))
    if "forward" in maneuvers:
        base = params if params is not None else _core.Params()
        relative = base.replace(airflow="relative")
        fast = [fast_flight_row(f, "hover") for f in flights if f.maneuver == "forward"]
        fast += [fast_flight_row(fly(c, "forward", params=relative, gains=gains), "relative") for c in CONTROLLERS]
        write_csv(out_dir / "fast_flight.csv", fast, FAST_COLUMNS)
        (out_dir / "fast_flight.md").write_text(fast_markdown(fast))
    write_versions(out_dir)
    return rows


def cmd_bench(args: argparse.Namespace) -> None:
    out = Path(args.out)
    run_bench(out, params=load_params(args.config), gains=args.gains, progress=not args.quiet)
    print((out / "energy_per_maneuver.md").read_text(), end="")
    print(f"wrote {out}/energy_per_maneuver.csv, .md, .png, versions.json and plots/")
