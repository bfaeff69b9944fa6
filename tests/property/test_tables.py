"""Property tests of the result tables (flapmav_env.study.tables.write_csv): no NaN or infinity
reaches a table, whatever its type (Python or NumPy floats)."""

from __future__ import annotations

import csv
import math

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from flapmav_env.study.tables import write_csv

from .conftest import counted
from .strategies import NASTY_FLOATS, attempt

cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(NASTY_FLOATS),
    st.floats(allow_nan=True, allow_infinity=True).map(np.float32),
    st.floats(allow_nan=True, allow_infinity=True).map(np.float64),
    st.integers(-(2**70), 2**70),
    st.none(),
    st.booleans(),
    st.text(alphabet="abcxyz ", max_size=5),  # no text that reads as "nan" or "inf"
)


@given(rows=st.lists(st.fixed_dictionaries({"a": cell, "b": cell}), max_size=4))
@example(rows=[{"a": np.float32("nan"), "b": 1.0}])  # written as "nan" before
@counted("tables.write_csv")
def test_write_csv_never_writes_a_non_finite_number(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("t") / "t.csv"
    ok, _ = attempt(write_csv, path, rows, ["a", "b"], names=("a", "b"))
    bad = any(isinstance(v, (float, np.floating)) and not math.isfinite(v) for r in rows for v in r.values())
    assert ok == (not bad)
    if ok:
        with path.open() as fh:
            for row in csv.DictReader(fh):
                for v in row.values():
                    assert v.strip().lower() not in ("nan", "inf", "-inf")
