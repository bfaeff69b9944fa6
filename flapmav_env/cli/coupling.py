"""``flapmav coupling``: the decoupling study (:mod:`flapmav_env.study.coupling`).

Writes into the output folder ``coupling.csv`` (the four correlations at every grid point,
per averaging), ``coupling.md`` (the decoupled bandwidth per averaging) and
``coupling.png`` (the surfaces)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from ..plots.coupling import plot_surfaces
from ..study.coupling import AVERAGINGS, COLUMNS, CouplingSetup, markdown, study
from ..study.tables import write_csv, write_versions
from .common import load_params


def cmd_coupling(args: argparse.Namespace) -> None:
    setup = CouplingSetup(
        delta_k_amplitude=args.delta_k_amplitude,
        psi0_amplitude=args.psi0_amplitude,
        f_min_hz=args.f_min_hz,
        f_max_hz=args.f_max_hz,
        n=args.n,
        duration_s=args.duration_s,
        ideal_min=args.ideal_min,
        disturbance_max=args.disturbance_max,
    )
    averagings = AVERAGINGS if args.averaging == "both" else (args.averaging,)
    rows = study(setup, load_params(args.config), averagings, progress=not args.quiet)
    out = Path(args.out)
    files = [write_csv(out / "coupling.csv", rows, COLUMNS), plot_surfaces(rows, out / "coupling.png")]
    (out / "coupling.md").write_text(markdown(rows, setup))
    files.append(write_versions(out))
    print((out / "coupling.md").read_text(), end="")
    for f in [*files, out / "coupling.md"]:
        print(f)


def add_parser(add: Callable[..., argparse.ArgumentParser], finite: Callable[[str], float]) -> None:
    """The ``coupling`` subcommand (``add`` is the parser's own helper)."""
    setup = CouplingSetup()
    c = add(
        "coupling",
        cmd_coupling,
        "The decoupling study around hover (thesis §5.3.2): correlations of ideal, disturbance and overall forces over (f_K, f_Psi).",
    )
    c.add_argument("--out", required=True, metavar="DIR", help="output folder")
    c.add_argument(
        "--averaging",
        choices=("both", *AVERAGINGS),
        default="both",
        help="once a cycle, a sliding one-cycle window, or both (default both)",
    )
    c.add_argument(
        "--delta-k-amplitude",
        type=finite,
        default=setup.delta_k_amplitude,
        metavar="X",
        help=f"δK sine amplitude (default {setup.delta_k_amplitude:g})",
    )
    c.add_argument(
        "--psi0-amplitude",
        type=finite,
        default=setup.psi0_amplitude,
        metavar="RAD",
        help=f"psi0 sine amplitude (default {setup.psi0_amplitude:g})",
    )
    c.add_argument(
        "--f-min-hz",
        type=finite,
        default=setup.f_min_hz,
        metavar="F",
        help=f"lowest frequency (default {setup.f_min_hz:g})",
    )
    c.add_argument(
        "--f-max-hz",
        type=finite,
        default=setup.f_max_hz,
        metavar="F",
        help=f"highest frequency (default {setup.f_max_hz:g})",
    )
    c.add_argument(
        "--n", type=int, default=setup.n, metavar="N", help=f"grid points in each frequency (default {setup.n})"
    )
    c.add_argument(
        "--duration-s",
        type=finite,
        default=setup.duration_s,
        metavar="S",
        help=f"recorded time of each run (default {setup.duration_s:g})",
    )
    c.add_argument(
        "--ideal-min",
        type=finite,
        default=setup.ideal_min,
        metavar="R",
        help=f"decoupled: r(ideal, overall) at least this (default {setup.ideal_min:g})",
    )
    c.add_argument(
        "--disturbance-max",
        type=finite,
        default=setup.disturbance_max,
        metavar="R",
        help=f"decoupled: |r(disturbance, overall)| at most this (default {setup.disturbance_max:g})",
    )
    c.add_argument("--quiet", action="store_true", help="no progress bar")
