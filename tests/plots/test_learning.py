"""flapmav_env.plots.learning: learning curves with their bands, one panel per group, as a PNG."""

import pytest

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


def test_many_curves_wrap_into_rows_of_five(tmp_path):
    curve = Curve("PPO-MIM w8 (Hover, 2M steps) on FlapMAV-Hover-v4", [1e3, 2e3], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0], 1)
    png = plot_learning_curves([curve] * 12, tmp_path / "grid.png").read_bytes()
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (5 * 450, 3 * 380)


def test_no_columns_and_no_curves_are_refused(tmp_path):
    curve = Curve("PPO-MIM w2", [1e3], [0.0], [0.0], [0.0], 1)
    with pytest.raises(ValueError, match="columns = 0"):
        plot_learning_curves([curve], tmp_path / "none.png", columns=0)
    with pytest.raises(ValueError, match="curves is empty"):
        plot_learning_curves([], tmp_path / "none.png")
