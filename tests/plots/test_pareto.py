"""flapmav_env.plots.pareto: the energy-tracking front, one panel per maneuver, as a PNG."""

from flapmav_env.plots.pareto import plot_pareto
from flapmav_env.study.aggregate import aggregate
from tests.study.test_aggregate import study


def test_plot_pareto_writes_a_png(tmp_path):
    rows = study() + [dict(r, agent="PPO-MIM w8") for r in study() if r["agent"] == "PPO-MIM w2"]
    path = plot_pareto(aggregate(rows), tmp_path / "sub" / "pareto.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_learned_kind_is_a_line_of_its_own():
    from flapmav_env.plots.pareto import _NAME

    parsed = [
        (m["actuation"], m["w"], m["rest"])
        for m in map(
            _NAME.fullmatch,
            ("PPO-MIM w0.5", "PPO-MIM+roll-residual w8 (RandomRegimes)", "PPO-SCFM-residual w8 (RandomRegimes)"),
        )
    ]
    assert parsed == [
        ("MIM", "0.5", ""),
        ("MIM+roll-residual", "8", " (RandomRegimes)"),
        ("SCFM-residual", "8", " (RandomRegimes)"),
    ]


def test_the_specialists_of_every_maneuver_are_one_kind_and_their_budget_a_note():
    from flapmav_env.plots.pareto import _parse

    maneuvers = ("Hover", "Circle")
    assert _parse("PPO-MIM w8 (Hover, 2M steps)", maneuvers) == (("MIM", " (specialist)"), 8.0, ", 2M steps")
    assert _parse("PPO-MIM w8 (Circle)", maneuvers) == (("MIM", " (specialist)"), 8.0, "")
    assert _parse("PPO-SCFM w8 (Hover, 0.6M steps)", maneuvers)[0] == ("SCFM", " (specialist)")
    # A policy of a training task that is no maneuver keeps its name as its kind.
    assert _parse("PPO-MIM w8 (RandomRegimes)", maneuvers) == (("MIM", " (RandomRegimes)"), 8.0, "")
    assert _parse("MIM", maneuvers) is None
