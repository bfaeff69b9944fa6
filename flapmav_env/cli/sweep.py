"""``flapmav sweep``: the force sweeps computed (:mod:`flapmav_env.study.sweep`), written as CSV,
and drawn (:mod:`flapmav_env.plots.sweep`).

Writes into the output folder:

- ``sweep.csv``: the MIM plane, one row per grid point of log10(k_rot) x psi0, forces in
  body weights (bw) and powers in W;
- ``sweep_heatmaps.png``: lift, thrust and lateral force over it, k_op marked;
- ``sweep_sections.png``: its two cross-sections through hover (psi0 = 0 against k_rot,
  and k_rot = k_op against psi0), each computed on its own fine line through the trim;
- ``sweep_scfm.csv``, ``sweep_scfm_heatmaps.png``, ``sweep_scfm_sections.png``: the same
  for the SCFM plane, the stroke frequency x the split at k_rot = k_op and psi0 = 0;
- ``sweep_power.png``: the stroke power over both planes, with the hover-lift line;
- ``force_costs.csv`` and ``.md``: what a newton of lift and of thrust costs each method
  at hover (:func:`flapmav_env.study.sweep.force_costs`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import _core
from ..plots.sweep import plot_heatmaps, plot_power, plot_sections
from ..study.sweep import (
    COST_COLUMNS,
    ScfmGrid,
    SweepGrid,
    compute_grid,
    compute_scfm_grid,
    cross_sections,
    force_costs,
    force_costs_markdown,
    mim_lines,
    mim_plane,
    scfm_lines,
    scfm_plane,
    scfm_sections,
    write_scfm_csv,
    write_sweep_csv,
)
from ..study.tables import write_csv, write_versions
from .common import load_params


def run_sweep(
    params: _core.Params, grid: SweepGrid, out_dir: Path, progress: bool = True, scfm: ScfmGrid = ScfmGrid()
) -> list[Path]:
    """Computes the sweeps and writes the CSVs, the tables and the plots into ``out_dir``; returns the files."""
    out_dir.mkdir(parents=True, exist_ok=True)
    weight = params.weight_N
    sections = cross_sections(params, grid)  # first: a vehicle without a hover trim fails at once
    mim = mim_plane(grid, compute_grid(params, grid, progress), sections.k_op)
    plane = scfm_plane(scfm, compute_scfm_grid(params, scfm, progress), params)
    costs = force_costs(params)
    hover_power = _core.stroke_average(sections.k_op, 0.0, params=params).stroke_power_W
    (out_dir / "force_costs.md").write_text(force_costs_markdown(costs, hover_power))
    return [
        write_sweep_csv(out_dir / "sweep.csv", grid, mim.data, weight),
        plot_heatmaps(mim, weight, out_dir / "sweep_heatmaps.png"),
        plot_sections(mim_lines(sections), weight, out_dir / "sweep_sections.png"),
        write_scfm_csv(out_dir / "sweep_scfm.csv", scfm, plane.data, weight),
        plot_heatmaps(plane, weight, out_dir / "sweep_scfm_heatmaps.png"),
        plot_sections(scfm_lines(scfm_sections(params, scfm)), weight, out_dir / "sweep_scfm_sections.png"),
        plot_power([mim, plane], weight, out_dir / "sweep_power.png"),
        write_csv(out_dir / "force_costs.csv", costs, COST_COLUMNS),
        out_dir / "force_costs.md",
        write_versions(out_dir),
    ]


def cmd_sweep(args: argparse.Namespace) -> None:
    grid = SweepGrid(
        log10_krot_min=args.log10_krot_min,
        log10_krot_max=args.log10_krot_max,
        n_krot=args.n_krot,
        psi0_max_deg=args.psi0_max_deg,
        n_psi0=args.n_psi0,
    )
    scfm = ScfmGrid(
        frequency_hz_min=args.frequency_hz_min,
        frequency_hz_max=args.frequency_hz_max,
        n_frequency=args.n_frequency,
        split_min=args.split_min,
        split_max=args.split_max,
        n_split=args.n_split,
    )
    files = run_sweep(load_params(args.config), grid, Path(args.out), progress=not args.quiet, scfm=scfm)
    for f in files:
        print(f)
