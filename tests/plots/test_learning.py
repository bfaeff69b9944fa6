"""flapmav_env.plots.learning: learning curves with their bands, one panel per group, as a PNG."""

from flapmav_env.plots.learning import Curve, plot_learning_curves


def test_plot_learning_curves_writes_a_png(tmp_path):
    curves = [
        Curve(
            "PPO-MIM w2 on FlapMAV-RandomWaypoints-v4",
            [1e3, 2e3, 3e3],
            [-5.0, 1.0, 3.0],
            [-6.0, 0.0, 2.5],
            [-4.0, 2.0, 3.5],
            5,
        ),
        Curve("PPO-MIM w2 (Hover) on FlapMAV-Hover-v4", [1e3, 2e3], [0.0, 2.0], [0.0, 2.0], [0.0, 2.0], 1),
    ]
    path = plot_learning_curves(curves, tmp_path / "sub" / "learning_curves.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot_learning_curves(curves[:1], tmp_path / "one.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
