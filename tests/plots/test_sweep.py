"""flapmav_env.plots.sweep: the heatmaps and the cross-sections of the force sweep as PNGs."""

import flapmav_env as fm
from flapmav_env.plots.sweep import plot_heatmaps, plot_power, plot_sections
from flapmav_env.study.sweep import (
    ScfmGrid,
    SweepGrid,
    compute_grid,
    compute_scfm_grid,
    cross_sections,
    mim_lines,
    mim_plane,
    scfm_lines,
    scfm_plane,
    scfm_sections,
)

PNG = b"\x89PNG\r\n\x1a\n"


def test_the_heatmaps_and_the_sections_are_pngs(tmp_path):
    params = fm.Params()
    grid = SweepGrid(n_krot=5, n_psi0=3)
    sections = cross_sections(params, grid)
    mim = mim_plane(grid, compute_grid(params, grid, progress=False), sections.k_op)
    heat = plot_heatmaps(mim, params.weight_N, tmp_path / "h.png")
    cuts = plot_sections(mim_lines(sections), params.weight_N, tmp_path / "s.png")
    assert heat.read_bytes()[:8] == PNG and cuts.read_bytes()[:8] == PNG


def test_the_scfm_plane_and_the_power_maps_are_pngs(tmp_path):
    params = fm.Params()
    grid = ScfmGrid(n_frequency=4, n_split=3)
    scfm = scfm_plane(grid, compute_scfm_grid(params, grid, progress=False), params)
    mim_grid = SweepGrid(n_krot=5, n_psi0=3)
    mim = mim_plane(mim_grid, compute_grid(params, mim_grid, progress=False), fm.trim().k_op)
    paths = [
        plot_heatmaps(scfm, params.weight_N, tmp_path / "h.png"),
        plot_sections(scfm_lines(scfm_sections(params, grid)), params.weight_N, tmp_path / "s.png"),
        plot_power([mim, scfm], params.weight_N, tmp_path / "p.png"),
    ]
    assert all(p.read_bytes()[:8] == PNG for p in paths)
