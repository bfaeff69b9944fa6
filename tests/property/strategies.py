"""What the property tests feed the entry points, and what they hold the answers to: a
clean error (a ``ValueError`` or ``TypeError`` with a one-line message) or a finite result.
PyO3's ``PanicException`` derives from ``BaseException``, so it is never caught here: it
fails the test, as any other exception does."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from hypothesis import strategies as st

NASTY_FLOATS = [
    math.nan,
    math.inf,
    -math.inf,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1e-300,
    1e308,
    -1e308,
    1.7976931348623157e308,
    0.0,
    -0.0,
    -1.0,
]

#: Any float, the edges first: NaN, infinities, subnormals, huge and tiny values.
floats = st.one_of(st.sampled_from(NASTY_FLOATS), st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True))
#: Integers a C long holds (larger ones have a test of their own in test_config).
ints = st.one_of(
    st.sampled_from([0, 1, -1, 7, 8, 2**31, 2**32 - 1, 2**32, 2**63 - 1, -(2**63)]), st.integers(-(2**63), 2**63 - 1)
)
#: The wrong types: str, None, list, bool, dict (and bytes, a tuple, a complex).
wrong_types = st.one_of(
    st.text(max_size=6),
    st.none(),
    st.lists(st.one_of(st.floats(), st.integers(-5, 5)), max_size=4),
    st.booleans(),
    st.dictionaries(st.text(max_size=4), st.integers(-3, 3), max_size=2),
    st.sampled_from([b"1.0", (1.0,), 1j, object()]),
)
#: A value for any setting.
hostile = st.one_of(floats, ints, wrong_types)


def clean_error(e: BaseException, *names: str) -> None:
    """``e`` is a clean error: a ValueError or TypeError, one non-empty line, naming one of
    ``names`` (if any are given)."""
    assert isinstance(e, (ValueError, TypeError)), f"{type(e).__name__}: {e}"
    message = str(e)
    assert message.strip(), f"{type(e).__name__} with no message"
    assert "\n" not in message.strip(), f"a message of several lines: {message!r}"
    if names:
        assert any(n in message for n in names), f"the message names none of {names}: {message!r}"


def attempt(
    f: Callable[..., Any],
    /,
    *args: Any,
    names: tuple[str, ...] = (),
    errors: tuple[type[BaseException], ...] = (ValueError, TypeError),
    **kwargs: Any,
) -> tuple[bool, Any]:
    """Runs ``f``: (True, its result), or (False, the error) if it raised a clean error;
    anything else propagates (and fails the test)."""
    try:
        return True, f(*args, **kwargs)
    except errors as e:
        clean_error(e, *names)
        return False, e


def assert_finite(value: Any, where: str = "output") -> None:
    """No NaN or infinity anywhere in ``value`` (numbers, arrays, dicts, lists, objects with
    a ``COLUMNS`` table of float attributes)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, (int, float, np.floating, np.integer)):
        assert math.isfinite(value), f"{where} = {value}"
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert np.all(np.isfinite(value)), f"{where} holds non-finite values"
    elif isinstance(value, Mapping):
        for k, v in value.items():
            assert_finite(v, f"{where}[{k!r}]")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            assert_finite(v, f"{where}[{i}]")
    elif hasattr(value, "COLUMNS"):
        for c in value.COLUMNS:
            assert_finite(getattr(value, c["name"]), f"{where}.{c['name']}")


def same_value(given: Any, stored: Any) -> bool:
    """Whether a setting read back is the one given (no silent clamping or rounding)."""
    if isinstance(given, float) and isinstance(stored, float):
        return given == stored or (math.isnan(given) and math.isnan(stored))
    if isinstance(given, (list, tuple)) and isinstance(stored, (list, tuple)):
        return len(given) == len(stored) and all(same_value(a, b) for a, b in zip(given, stored))
    if isinstance(given, int) and not isinstance(given, bool) and isinstance(stored, float):
        return float(given) == stored
    return given == stored
