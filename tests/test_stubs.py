"""The typed stubs of the extension match it (mypy.stubtest)."""

import re
import subprocess
import sys
from pathlib import Path

import flapmav_env as fm
from flapmav_env import _core


def test_stubs_match_the_extension():
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "flapmav_env._core"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_package_type_checks():
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--ignore-missing-imports", "flapmav_env"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout + r.stderr


def _stub_attributes(cls: str) -> list[str]:
    stub = (Path(fm.__file__).parent / "_core.pyi").read_text()
    block = stub.split(f"class {cls}:")[1].split("\nclass ")[0].split("\ndef ")[0]
    return re.findall(r"^    ([a-z]\w*): [^=(\n]+$", block, re.M)


def test_the_stub_lists_the_fields_of_every_table_in_their_order():
    # The attributes read through __getattr__ are the core's tables; the stub must name
    # the same ones, in the same order.
    assert _stub_attributes("Params") == [f["name"] for f in fm.Params.fields()]
    assert _stub_attributes("EnvConfig") == [f["name"] for f in fm.EnvConfig.fields()]
    assert _stub_attributes("SysidSetup") == [f["name"] for f in _core.SysidSetup.fields()]
    assert _stub_attributes("CouplingSetup") == [f["name"] for f in _core.CouplingSetup.fields()]
    assert _stub_attributes("StrokeAverages") == [c["name"] for c in _core.StrokeAverages.COLUMNS]
    assert _stub_attributes("Trim") == [c["name"] for c in _core.Trim.COLUMNS]
    a, t = fm.stroke_average(4e-3), fm.trim()
    assert all(isinstance(getattr(a, c["name"]), float) for c in _core.StrokeAverages.COLUMNS)
    assert all(isinstance(getattr(t, c["name"]), float) for c in _core.Trim.COLUMNS)
    assert not hasattr(a, "lift") and not hasattr(t, "lift")
    # Tab completion sees the fields beside the methods.
    assert {"lift_N", "pitch_max"} <= set(dir(a)) and {"k_op", "peak_lift_N"} <= set(dir(t))
    assert {"rho", "to_dict", "weight_N"} <= set(dir(fm.Params())) and {"w_alive", "replace"} <= set(
        dir(fm.EnvConfig())
    )
