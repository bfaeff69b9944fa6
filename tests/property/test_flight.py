"""Property tests of the flights (flapmav_env.study.flight): ``fly`` with any controller,
maneuver name, duration, vehicle and gains, and waypoint files (the format of ``flapmav
fly --maneuver FILE``: TOML ``[[waypoint]]`` tables of t, x, z and optional y, or a CSV
with a header naming t, x, z): non-monotone and duplicate times, NaN, empty, huge. Losing
control is data (``lost_control``), never an error; no NaN reaches a summary or history."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from flapmav_env import _core
from flapmav_env._core import MAX_DURATION_S
from flapmav_env.study.flight import CONTROLLERS, MANEUVERS, fly

from .conftest import counted, scaled
from .strategies import NASTY_FLOATS, assert_finite, attempt, hostile

# Short flights only: the duration is capped here so that an example costs milliseconds.
SHORT_S = 0.6

coordinate = st.one_of(st.floats(-2, 2), st.sampled_from(NASTY_FLOATS), st.floats(allow_nan=True, allow_infinity=True))
time_s = st.one_of(
    st.floats(0.01, 1.0),
    st.sampled_from([0.0, -1.0, 5e-324, 1e-300, 1e-9, math.nan, math.inf, 1e6, 1e308]),
    st.floats(),
)
waypoint = st.tuples(time_s, coordinate, coordinate, st.one_of(st.none(), coordinate))


def _number(v: float) -> str:
    return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))


def _toml(points) -> str:
    out = []
    for t, x, z, y in points:
        out.append(
            f"[[waypoint]]\nt = {_number(t)}\nx = {_number(x)}\nz = {_number(z)}\n"
            + ("" if y is None else f"y = {_number(y)}\n")
        )
    return "".join(out)


def _csv(points) -> str:
    with_y = any(p[3] is not None for p in points)
    head = "t,x,z,y\n" if with_y else "t,x,z\n"
    return head + "".join(
        ",".join(_number(v) for v in ((t, x, z, 0.0 if y is None else y) if with_y else (t, x, z))) + "\n"
        for t, x, z, y in points
    )


def _check_flight(flight):
    assert_finite(flight.summary, "summary")
    for name, column in flight.history.items():
        assert_finite(column, f"history[{name!r}]")
    assert isinstance(flight.lost_control, bool)


# Segments of under a microsecond (which gave NaN reference accelerations, and are now
# refused) have a regression test of their own below; this test leaves them out.
def _no_tiny_segments(points) -> bool:
    times = [p[0] for p in points if isinstance(p[0], float) and math.isfinite(p[0])]
    prev = 0.0
    for t in times:
        if 0 < t - prev < 1e-6:
            return False
        prev = t
    return True


@given(
    points=st.lists(waypoint, max_size=5),
    fmt=st.sampled_from(["toml", "csv"]),
    controller=st.sampled_from(CONTROLLERS),
    truncate=st.one_of(st.none(), st.integers(0, 80)),
)
@example(
    points=[(1.0, 0.0, 0.0, None), (1.0, 0.1, 0.0, None)], fmt="csv", controller="mim", truncate=None
)  # duplicate times
@example(
    points=[(2.0, 0.0, 0.0, None), (1.0, 0.0, 0.0, None)], fmt="toml", controller="mim", truncate=None
)  # not monotone
@example(points=[], fmt="csv", controller="scfm", truncate=None)  # empty
@example(points=[(math.nan, 0.0, 0.0, None)], fmt="toml", controller="mim", truncate=None)
@example(points=[(1e6, 0.0, 0.0, None)], fmt="csv", controller="mim", truncate=None)  # ran for days before
@example(points=[(0.5, 1e308, 0.0, None)], fmt="csv", controller="scfm", truncate=None)  # huge: loses control, as data
@example(points=[(0.5, 0.2, 0.1, 0.3)], fmt="toml", controller="mim", truncate=17)  # truncated bytes
@counted("flight.fly.waypoints")
def test_waypoint_files(tmp_path_factory, points, fmt, controller, truncate):
    if not _no_tiny_segments(points):
        return
    text = _toml(points) if fmt == "toml" else _csv(points)
    if truncate is not None:
        text = text[:truncate]
    path = tmp_path_factory.mktemp("wp") / f"path.{fmt}"
    path.write_text(text)
    try:
        duration = _core.maneuver_reference(str(path), np.zeros(1))[1]
    except ValueError:  # refused by the core: fly must refuse it too, on one line
        ok, _ = attempt(fly, controller, path)
        assert not ok
        return
    ok, flight = attempt(
        fly,
        controller,
        path,
        duration_s=min(duration, SHORT_S),
        names=("duration_s", "bias", "psi0", "krot", "omega", "split"),
    )
    if ok:
        _check_flight(flight)
    if duration > MAX_DURATION_S:
        ok, _ = attempt(fly, controller, path, names=("lasts",))
        assert not ok


@given(t=st.sampled_from([5e-324, 1e-300, 1e-12]))
@example(t=5e-324)
@counted("flight.fly.waypoints")
def test_waypoints_of_tiny_segments(tmp_path_factory, t):
    path = tmp_path_factory.mktemp("wp") / "tiny.csv"
    path.write_text(f"t,x,z\n{t!r},1,1\n")
    ok, flight = attempt(fly, "mim", path, duration_s=0.2, names=("waypoint", "t ="))
    if ok:
        _check_flight(flight)


@given(extra=st.sampled_from(["0", "nan", "x"]))
@example(extra="0")
@counted("flight.fly.waypoints")
def test_waypoint_rows_longer_than_the_header(tmp_path_factory, extra):
    path = tmp_path_factory.mktemp("wp") / "long.csv"
    path.write_text(f"t,x,z\n0.5,0,0,{extra}\n")
    ok, _ = attempt(_core.maneuver_reference, str(path), np.zeros(1))
    assert not ok, "a row with an extra cell was accepted"


@given(
    controller=st.one_of(st.sampled_from(CONTROLLERS), st.text(max_size=4)),
    maneuver=st.one_of(st.sampled_from(MANEUVERS), st.text(max_size=8)),
    duration=st.one_of(st.none(), st.floats(0.01, SHORT_S), hostile),
)
@example(controller="mim", maneuver="hover", duration=1e308)  # ran "forever" before
@example(controller="mim", maneuver="hover", duration=math.nan)
@example(controller="scfm", maneuver="forward", duration=5e-324)
@scaled(0.7)
@counted("flight.fly")
def test_fly_any_controller_maneuver_and_duration(controller, maneuver, duration):
    if duration is None and maneuver in MANEUVERS:
        duration = SHORT_S
    if isinstance(duration, (int, float)) and not isinstance(duration, bool) and SHORT_S < duration <= MAX_DURATION_S:
        duration = SHORT_S
    ok, flight = attempt(
        fly,
        controller,
        maneuver,
        duration_s=duration,
        names=("controller", "maneuver", "duration_s", "cannot read", "extension"),
        errors=(ValueError, TypeError, OSError),
    )
    if ok:
        _check_flight(flight)


@given(
    name=st.sampled_from([f["name"] for f in _core.Params.fields()]),
    value=st.one_of(st.floats(), st.sampled_from(NASTY_FLOATS)),
    controller=st.sampled_from(CONTROLLERS),
)
@example(name="m_body", value=1e308, controller="mim")
@example(name="b_v", value=1e300, controller="scfm")
@scaled(0.7)
@counted("flight.fly")
def test_fly_any_vehicle(name, value, controller):
    ok, p = attempt(_core.Params, **{name: value})
    if not ok or p.substeps_per_cycle > 400 or p.warmup_cycles > 40:
        return
    ok, flight = attempt(fly, controller, "hover", duration_s=0.2, params=p)
    if ok:
        _check_flight(flight)
