"""flapmav_env.plots.bench: the energy per maneuver as a PNG."""

from flapmav_env.plots.bench import plot_energy_bars


def test_plot_energy_bars_writes_a_png(tmp_path):
    rows = [
        {"maneuver": m, "controller": c, "energy_J": e}
        for m, c, e in (("hover", "mim", 2.2), ("hover", "scfm", 2.1), ("line", "mim", 15.5), ("line", "scfm", 15.2))
    ]
    path = plot_energy_bars(rows, tmp_path / "sub" / "energy.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
