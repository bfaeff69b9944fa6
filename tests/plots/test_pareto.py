"""flapmav_env.plots.pareto: the energy-tracking front, one panel per maneuver, as a PNG."""

from flapmav_env.plots.pareto import plot_pareto
from flapmav_env.study.aggregate import aggregate
from tests.study.test_aggregate import study


def test_plot_pareto_writes_a_png(tmp_path):
    rows = study() + [dict(r, agent="PPO-MIM w8") for r in study() if r["agent"] == "PPO-MIM w2"]
    path = plot_pareto(aggregate(rows), tmp_path / "sub" / "pareto.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
