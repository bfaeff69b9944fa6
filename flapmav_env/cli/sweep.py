"""``flapmav sweep``: the force sweep computed (:mod:`flapmav_env.sweep`), written as
``sweep.csv``, and drawn (:mod:`flapmav_env.plots.sweep`).

Writes into the output folder:

- ``sweep.csv``: one row per grid point, forces in body weights (bw) and power in W;
- ``sweep_heatmaps.png``: lift, thrust and lateral force over the grid, k_op marked;
- ``sweep_sections.png``: the two cross-sections through hover (psi0 = 0 against k_rot,
  and k_rot = k_op against psi0), each computed on its own fine line through the trim.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import _core
from ..plots.sweep import plot_heatmaps, plot_sections
from ..sweep import SweepGrid, compute_grid, cross_sections, write_sweep_csv
from .common import load_params


def run_sweep(params: _core.Params, grid: SweepGrid, out_dir: Path, progress: bool = True) -> list[Path]:
    """Computes the sweep and writes the CSV and the plots into ``out_dir``; returns the files."""
    out_dir.mkdir(parents=True, exist_ok=True)
    weight = params.weight_N
    sections = cross_sections(params, grid)  # first: a vehicle without a hover trim fails at once
    data = compute_grid(params, grid, progress)
    return [
        write_sweep_csv(out_dir / "sweep.csv", grid, data, weight),
        plot_heatmaps(grid, data, weight, sections.k_op, out_dir / "sweep_heatmaps.png"),
        plot_sections(sections, weight, out_dir / "sweep_sections.png"),
    ]


def cmd_sweep(args: argparse.Namespace) -> None:
    grid = SweepGrid(
        log10_krot_min=args.log10_krot_min,
        log10_krot_max=args.log10_krot_max,
        n_krot=args.n_krot,
        psi0_max_deg=args.psi0_max_deg,
        n_psi0=args.n_psi0,
    )
    files = run_sweep(load_params(args.config), grid, Path(args.out), progress=not args.quiet)
    for f in files:
        print(f)
