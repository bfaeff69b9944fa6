"""flapmav_env.study.coupling: the correlation, the criterion and its bandwidth, and the study's
surfaces on a small grid."""

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env import _core
from flapmav_env.study import coupling

from .setups import check_ranges


def test_the_correlation_of_a_signal_with_itself_is_one():
    x = np.sin(np.linspace(0, 7, 301)) + 0.1 * np.random.default_rng(0).normal(size=301)
    assert coupling.correlation(x, x) == pytest.approx(1.0, abs=1e-12)
    assert coupling.correlation(x, -3 * x + 2) == pytest.approx(-1.0, abs=1e-12)
    assert coupling.correlation(x, np.ones_like(x)) == 0.0  # a constant has no correlation


def test_the_bandwidth_is_where_every_point_below_is_decoupled():
    setup = coupling.CouplingSetup(f_min_hz=1.0, f_max_hz=3.0, n=3)
    good = {"r_lift_ideal": 0.95, "r_lift_disturbance": 0.1, "r_thrust_ideal": 0.99, "r_thrust_disturbance": -0.2}
    rows = [
        {"averaging": "cycle", "f_k_hz": a, "f_psi_hz": b, **good} for a in (1.0, 2.0, 3.0) for b in (1.0, 2.0, 3.0)
    ]
    assert coupling.bandwidth_hz(rows, setup) == 3.0
    rows[5] = {**rows[5], "r_thrust_disturbance": 0.5}  # (2, 3): breaks f = 3 only
    assert coupling.bandwidth_hz(rows, setup) == 2.0
    rows[0] = {**rows[0], "r_lift_ideal": 0.5}
    assert coupling.bandwidth_hz(rows, setup) is None
    assert "| cycle | none |" in coupling.markdown(rows, setup)


def test_the_study_gives_four_surfaces_per_averaging():
    setup = coupling.CouplingSetup(n=2, f_max_hz=6.0, duration_s=0.6)
    rows = coupling.study(setup, fm.Params(), progress=False)
    assert len(rows) == 8 and {r["averaging"] for r in rows} == {"cycle", "moving"}
    for r in rows:
        assert all(-1.0 <= r[c] <= 1.0 for c, _, _ in coupling.SURFACES)
    slow = next(r for r in rows if r["averaging"] == "moving" and r["f_k_hz"] == 1.0 and r["f_psi_hz"] == 1.0)
    assert slow["r_lift_ideal"] > 0.9 and slow["r_thrust_ideal"] > 0.99  # slow commands: each force follows its own


def test_without_the_other_input_the_overall_force_is_the_ideal_one():
    params = fm.Params()
    k_op = fm.trim().k_op
    alone = coupling._run(params, k_op, 30, True, 0.05, 3.0, 0.0, 0.0)
    again = coupling._run(params, k_op, 30, True, 0.05, 3.0, 0.0, 5.0)
    assert coupling.correlation(alone["lift_N"], again["lift_N"]) == pytest.approx(1.0, abs=1e-12)


#: The setup's fields and their allowed ranges, as the core's table must give them.
RANGES = {
    "delta_k_amplitude": "(0, 0.05]",
    "psi0_amplitude": "(0, 0.1]",
    "f_min_hz": "(0, inf)",
    "f_max_hz": "(0, inf)",
    "n": "whole numbers in [2, 200]",
    "duration_s": "(0, 60]",
    "ideal_min": "(0, 1]",
    "disturbance_max": "[0, 1)",
}


def test_the_setup_is_the_cores_with_its_defaults():
    table = _core.CouplingSetup.fields()
    assert {f["name"]: f["range"] for f in table} == RANGES and all(f["doc"] and f["unit"] for f in table)
    setup = coupling.CouplingSetup()
    assert isinstance(setup, _core.CouplingSetup) and setup == _core.CouplingSetup()
    assert setup.to_dict() == {f["name"]: f["default"] for f in table}
    for f in table:
        assert getattr(setup, f["name"]) == f["default"] and type(getattr(setup, f["name"])) is type(f["default"])
    assert np.array_equal(setup.frequencies_hz(), np.linspace(setup.f_min_hz, setup.f_max_hz, setup.n))
    assert repr(coupling.CouplingSetup(n=3)) == "CouplingSetup(n=3)"
    changed = setup.replace(n=3)
    assert type(changed) is coupling.CouplingSetup and len(changed.frequencies_hz()) == 3
    with pytest.raises(AttributeError):
        setup.n = 3  # immutable, as the dataclass was


def test_every_range_is_enforced():
    assert (
        check_ranges(coupling.CouplingSetup, {"f_max_hz": {"f_min_hz": 1e-13}}) == 28
    )  # 4 a bounded range, 2 a half-line


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (
            dict(psi0_amplitude=0.2),
            "psi0_amplitude = 0.2 rad (11.459156 deg) is outside the allowed range (0, 0.1] rad",
        ),
        (dict(n=1), "n = 1.0 is outside the allowed range whole numbers in [2, 200]"),
        (dict(f_min_hz=0.0), "f_min_hz = 0.0 Hz is outside the allowed range (0, inf) Hz"),
        (dict(f_min_hz=20.0), "f_min_hz = 20.0 Hz is outside the allowed range (0, f_max_hz = 20.0) Hz"),
        (dict(disturbance_max=1.0), "disturbance_max = 1.0 is outside the allowed range [0, 1)"),
        (
            dict(n=200, duration_s=2.5),
            "n^2 * duration_s = 200^2 * 2.5 s = 100000.0 s of recorded runs is outside the allowed range (0, 80000] s",
        ),
    ],
)
def test_a_bad_setup_is_refused_by_name(kwargs, needle):
    with pytest.raises(ValueError) as e:
        coupling.CouplingSetup(**kwargs)
    assert needle in str(e.value)


def test_an_unknown_averaging_is_refused():
    with pytest.raises(ValueError, match="averaging = 'window' is not one of cycle, moving"):
        coupling.study(coupling.CouplingSetup(n=2), fm.Params(), ("window",), progress=False)
