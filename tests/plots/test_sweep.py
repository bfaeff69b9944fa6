"""flapmav_env.plots.sweep: the heatmaps and the cross-sections of the force sweep as PNGs."""

import flapmav_env as fm
from flapmav_env.plots.sweep import plot_heatmaps, plot_sections
from flapmav_env.sweep import SweepGrid, compute_grid, cross_sections

PNG = b"\x89PNG\r\n\x1a\n"


def test_the_heatmaps_and_the_sections_are_pngs(tmp_path):
    params = fm.Params()
    grid = SweepGrid(n_krot=5, n_psi0=3)
    sections = cross_sections(params, grid)
    heat = plot_heatmaps(grid, compute_grid(params, grid, progress=False), params.weight_N, sections.k_op, tmp_path / "h.png")
    cuts = plot_sections(sections, params.weight_N, tmp_path / "s.png")
    assert heat.read_bytes()[:8] == PNG and cuts.read_bytes()[:8] == PNG
