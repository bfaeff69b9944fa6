"""``flapmav drift``: the drift while yawing toward a target (:mod:`flapmav_env.study.drift`).

Flies the family of turns (left and right, at each distance and bearing) with both
controllers, steering as the thesis has it, on the nominal vehicle and on one whose centre
of mass is moved to hover at zero stroke bias, and writes into the output folder
``drift.csv`` (one row per turn, controller and vehicle), ``drift.md`` (the summary per
controller and vehicle, the zero-bias u0, the drift per turn), ``drift.png`` and
``versions.json``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from ..plots.drift import plot_drift
from ..study.drift import BEARINGS_DEG, COLUMNS, DISTANCES_M, family, markdown, study
from ..study.tables import write_csv, write_versions
from .common import load_params


def cmd_drift(args: argparse.Namespace) -> None:
    turns = family(args.distances, args.bearings)  # bad values fail here, before any flight
    result = study(turns, params=load_params(args.config), progress=not args.quiet)
    out = Path(args.out)
    files = [write_csv(out / "drift.csv", result.rows, COLUMNS), plot_drift(result.rows, out / "drift.png")]
    (out / "drift.md").write_text(markdown(result))
    files += [out / "drift.md", write_versions(out)]
    if not args.quiet:
        print((out / "drift.md").read_text(), end="")
    for f in files:
        print(f)


def add_parser(add: Callable[..., argparse.ArgumentParser], finite: Callable[[str], float]) -> None:
    """The ``drift`` subcommand (``add`` is the parser's own helper)."""
    d = add(
        "drift",
        cmd_drift,
        "The sideways drift while yawing toward a target, per controller (thesis steering), with the stroke bias's "
        "roll coupling and without it (the CoM moved to hover at zero bias).",
    )
    d.add_argument("--out", required=True, metavar="DIR", help="output folder")
    d.add_argument(
        "--distances",
        type=finite,
        nargs="+",
        default=list(DISTANCES_M),
        metavar="M",
        help=f"target distances (m; default {' '.join(f'{x:g}' for x in DISTANCES_M)})",
    )
    d.add_argument(
        "--bearings",
        type=finite,
        nargs="+",
        default=list(BEARINGS_DEG),
        metavar="DEG",
        help=f"target bearings off the heading (°, each side; default {' '.join(f'{x:g}' for x in BEARINGS_DEG)})",
    )
    d.add_argument("--quiet", action="store_true", help="no progress bar and no table on stdout")
