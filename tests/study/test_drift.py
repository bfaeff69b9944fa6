"""flapmav_env.study.drift: the family's geometry, the zero-bias vehicle and the table, on
a few short turns."""

import math

import pytest

from flapmav_env import _core
from flapmav_env.study import drift
from flapmav_env.study.flight import fly, turn_row


def test_the_family_has_its_targets_at_the_stated_distances_and_bearings_left_is_plus_y():
    turns = drift.family()
    assert len(turns) == len(drift.SIDES) * len(drift.DISTANCES_M) * len(drift.BEARINGS_DEG) == 24
    for t in turns:
        x, y = t.target
        assert math.hypot(x, y) == pytest.approx(t.distance_m, rel=1e-12)
        assert math.degrees(math.atan2(abs(y), x)) == pytest.approx(t.bearing_deg, abs=1e-9)
        assert (y > 0) == (t.side == "left") and y != 0
        assert t.move_s == pytest.approx(drift.MOVE_S_PER_M * t.distance_m)
        assert t.duration_s == pytest.approx(drift.HOVER_S + (drift.MOVE_S_PER_M + drift.HOLD_S_PER_M) * t.distance_m)
    assert {(t.distance_m, t.bearing_deg) for t in turns} == {
        (d, b) for d in drift.DISTANCES_M for b in drift.BEARINGS_DEG
    }


def test_the_2_m_left_turn_at_90_deg_is_the_builtin_turn():
    (t,) = drift.family([2.0], [90.0], ["left"])
    assert t.target == (0.0, 2.0) and t.duration_s == 10.0
    assert turn_row(drift.fly_turn("scfm", t)) == turn_row(fly("scfm", "turn"))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"distances_m": [-1.0]}, "distance_m = -1 is outside the allowed range (0, 50] m"),
        ({"distances_m": [0.0]}, "distance_m = 0 is outside the allowed range (0, 50] m"),
        ({"bearings_deg": [181.0]}, "bearing_deg = 181 is outside the allowed range [0, 180] deg"),
        ({"bearings_deg": [math.nan]}, "bearing_deg = nan is outside"),
        ({"sides": ["up"]}, "side = 'up' is not one of left, right"),
    ],
)
def test_a_bad_family_is_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        drift.family(**kwargs)


def test_the_zero_bias_vehicle_hovers_within_the_tolerance():
    zero = drift.zero_bias_u0(duration_s=2.0)
    assert abs(math.degrees(zero.mean_bias)) <= drift.BIAS_TOL_DEG
    assert zero.params.u0 == zero.u0_m != _core.Params().u0
    again = [drift.hover_bias(c, zero.params, duration_s=2.0) for c in drift.CONTROLLERS]
    assert abs(math.degrees(sum(again) / len(again))) <= drift.BIAS_TOL_DEG
    assert all(abs(math.degrees(b)) < 1.0 for b in again)  # each, not just their mean, is near 0
    assert abs(math.degrees(drift.hover_bias("mim"))) > 1.0  # the nominal vehicle's is not


def test_the_table_has_no_nan_and_the_right_signs():
    turns = drift.family([1.0], [90.0, 135.0], ["left"], move_s_per_m=1.0, hold_s_per_m=0.5)
    assert turns[0].duration_s == pytest.approx(2.5)
    result = drift.study(turns, progress=False)
    rows = result.rows
    assert len(rows) == len(turns) * len(drift.CONTROLLERS) * len(drift.VEHICLES)
    assert set(rows[0]) == set(drift.COLUMNS)
    for r in rows:
        for k in drift.COLUMNS:
            v = r[k]
            assert not (isinstance(v, float) and not math.isfinite(v)), (k, r)
        assert r["drift_m"] >= 0 and r["closest_m"] >= 0 and r["energy_J"] > 0
        assert r["target_y_m"] > 0  # left
        assert r["variant"] == drift.STEERING
    assert {r["u0_m"] for r in rows if r["vehicle"] == drift.MOVED_COM} == {result.zero.u0_m}
    summary = drift.summary_rows(rows)
    assert [(s["vehicle"], s["controller"]) for s in summary] == [
        (v, c) for v in drift.VEHICLES for c in drift.CONTROLLERS
    ]
    for v in drift.VEHICLES:
        assert sum(s["drifts_less_on"] for s in summary if s["vehicle"] == v) <= len(turns)
    text = drift.markdown(result)
    assert "MIM drifts less than SCFM on " in text and "nan" not in text.lower()


def test_the_counts_skip_a_turn_that_a_controller_lost():
    row = {"vehicle": "nominal", "side": "left", "distance_m": 1.0, "bearing_deg": 90.0, "lost_control": False}
    rows = [
        {**row, "controller": "mim", "drift_m": 1.0},
        {**row, "controller": "scfm", "drift_m": 2.0},
        {**row, "bearing_deg": 45.0, "controller": "mim", "drift_m": 1.0, "lost_control": True},
        {**row, "bearing_deg": 45.0, "controller": "scfm", "drift_m": 2.0},
    ]
    assert drift.less_drift_counts(rows) == {("nominal", "mim"): 1, ("nominal", "scfm"): 0}
    assert drift.compared_turns(rows) == {"nominal": 1}
