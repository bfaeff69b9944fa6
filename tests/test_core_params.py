"""The Params class of the extension (flapmav_env._core): defaults come from Rust, overrides are checked, files load."""

import json
import math

import pytest

import flapmav_env as fm


def test_defaults_come_from_the_core_and_every_field_is_documented():
    fields = fm.Params.fields()
    p = fm.Params()
    assert len(fields) >= 30
    for f in fields:
        assert f["doc"] and f["unit"] and f["range"], f
        assert getattr(p, f["name"]) == f["default"]
    assert p.rho == 1.28 and p.stroke_omega == pytest.approx(50 * math.pi, rel=1e-15)
    assert p.weight_N == pytest.approx(0.03924, rel=1e-12)


def test_overrides_replace_and_round_trip_through_json(tmp_path):
    p = fm.Params(c_rot=math.pi / 2, substeps_per_cycle=200)
    assert p.c_rot == math.pi / 2 and p.substeps_per_cycle == 200 and p.rho == 1.28
    assert p.replace(rho=1.2).rho == 1.2 and p.rho == 1.28
    path = tmp_path / "p.json"
    path.write_text(p.to_json())
    assert fm.Params.from_file(path) == p
    assert "c_rot=" in repr(p) and "rho" not in repr(p)


def test_toml_config(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("m_body = 3.5e-3\nwarmup_cycles = 3\n")
    p = fm.Params.from_file(path)
    assert p.m_body == 3.5e-3 and p.warmup_cycles == 3


@pytest.mark.parametrize(
    "overrides, pattern",
    [
        ({"rho": math.nan}, r"rho = NaN .*\(0, inf\)"),
        ({"g": math.inf}, r"g = inf .*\(0, inf\)"),
        ({"stroke_split": 1.0}, r"stroke_split = 1\.0 is outside the allowed range \(0, 1\)"),
        ({"m_body": -1.0}, r"m_body = -1\.0 kg is outside"),
        (
            {"substeps_per_cycle": 4},
            r"substeps_per_cycle = 4\.0 is outside the allowed range whole numbers in \[8, 20000\]",
        ),
        ({"substeps_per_cycle": 2.5}, r"substeps_per_cycle = 2\.5: .*whole numbers in \[8, 20000\]"),
        ({"rhoo": 1.0}, r"unknown parameter \"rhoo\""),
        ({"krot_min": 0.1}, r"krot_min = 0\.1 must be below krot_max"),
    ],
)
def test_bad_params_are_refused_by_name(overrides, pattern):
    with pytest.raises(ValueError, match=pattern):
        fm.Params(**overrides)


def test_bad_config_files_name_the_file_and_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("rhoo = 1.0\n")
    with pytest.raises(ValueError, match=r"bad\.toml: unknown field `rhoo`"):
        fm.Params.from_file(path)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"stroke_split": 2.0}))
    with pytest.raises(ValueError, match=r"stroke_split = 2\.0"):
        fm.Params.from_file(path)
    with pytest.raises(ValueError, match="extension"):
        fm.Params.from_file(tmp_path / "p.yaml")
