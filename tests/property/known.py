"""Which of the core's known bugs the built extension still has, probed once (cheaply) at
import. A test of such a bug is ``xfail(strict=True)`` while the bug is there, and a plain
regression test once the extension is built from a core that fixes it: the Rust fixes
(commits 24f9e89 and 36e4ad3) landed while these tests were written, before the extension in
.venv was rebuilt."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from flapmav_env import _core


def _raises(f, kind=BaseException) -> BaseException | None:
    try:
        f()
    except kind as e:
        return e
    return None


def _multiline_toml() -> bool:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "p.toml"
        path.write_text("rho = 1.")
        e = _raises(lambda: _core.Params.from_file(path), ValueError)
    return e is not None and "\n" in str(e).strip()


def _tiny_segment() -> bool:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "tiny.csv"
        path.write_text("t,x,z\n5e-324,0,0\n")
        e = _raises(lambda: _core.fly("mim", str(path), duration_s=0.2, params=None, flight=None, record=False), ValueError)
    return e is not None and "NaN" in str(e)


def _stiff_batch() -> bool:
    e = _raises(lambda: _core.stroke_average_batch(np.array([1.0]), np.array([0.0])))
    if e is not None:
        return False
    out = _core.stroke_average_batch(np.array([1.0]), np.array([0.0]))
    return not all(np.all(np.isfinite(v)) for v in out.values())


_FLIGHT = _core.FlightConfig().to_dict()

#: bug name -> whether the extension has it.
CORE_BUGS: dict[str, bool] = {
    "ints_beyond_64_bits": isinstance(_raises(lambda: _core.Params(rho=2**70)), OverflowError),
    "newline_echoed": "\n" in str(_raises(lambda: _core.EnvConfig(actuation="\n")) or ""),
    "flight_type_errors": "limits" not in str(_raises(lambda: _core.FlightConfig(**{**_FLIGHT, "limits": 5e-324})) or "limits"),
    "multiline_toml": _multiline_toml(),
    "huge_init_offsets": _raises(lambda: _core.EnvConfig(init_position_m=1e308)) is None,
    "init_offsets_beyond_float32": _raises(lambda: _core.EnvConfig(init_velocity_mps=1e40)) is None,
    "tiny_waypoint_segments": _tiny_segment(),
    "stiff_batch_nan": _stiff_batch(),
}
assert all(isinstance(v, bool) for v in CORE_BUGS.values()) and not math.isnan(0.0)
