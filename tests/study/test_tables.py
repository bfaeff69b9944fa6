"""The result tables' writer (flapmav_env.study.tables): write_csv and cpu_model."""

import math

import pytest

from flapmav_env.study.tables import cpu_model, write_csv


def test_write_csv_formats_floats_to_6_digits_and_none_as_empty(tmp_path):
    rows = [
        {"name": "a", "x": 1.23456789, "n": 3, "flag": True, "why": None},
        {"name": "b", "x": 1e-12, "n": 0, "flag": False, "why": "box"},
    ]
    path = write_csv(tmp_path / "sub" / "t.csv", rows, ("name", "x", "n", "flag", "why"))
    assert path.read_text().splitlines() == ["name,x,n,flag,why", "a,1.23457,3,True,", "b,1e-12,0,False,box"]


def test_write_csv_writes_only_the_columns_in_their_order(tmp_path):
    path = write_csv(tmp_path / "t.csv", [{"a": 1.0, "b": 2.0, "c": 3.0}], ("c", "a"))
    assert path.read_text().splitlines() == ["c,a", "3,1"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_write_csv_refuses_a_non_finite_number(tmp_path, bad):
    with pytest.raises(ValueError, match=r"t\.csv: x = .* is not finite"):
        write_csv(tmp_path / "t.csv", [{"x": bad}], ("x",))


def test_cpu_model_names_a_cpu():
    assert isinstance(cpu_model(), str) and cpu_model()
