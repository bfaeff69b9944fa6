"""flapmav_env.plots.learning: learning curves, one panel per policy, as a PNG."""

from flapmav_env.plots.learning import plot_learning_curves


def test_plot_learning_curves_writes_a_png(tmp_path):
    curves = [("FlapMAV-Hover-v4 (seed 0)", [1e3, 2e3, 3e3], [-5.0, 1.0, 3.0]), ("FlapMAV-Line-v4 (seed 1)", [1e3, 2e3], [0.0, 2.0])]
    path = plot_learning_curves(curves, tmp_path / "sub" / "learning_curves.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot_learning_curves(curves[:1], tmp_path / "one.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
