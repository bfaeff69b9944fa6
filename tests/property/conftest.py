"""Property tests (issue 16, "Reliability, measured"): hypothesis profiles, and a count of
the examples each property test ran.

Profiles: ``ci`` (the default: bounded example counts, no deadline, so that the whole
folder runs in about a minute on 2 cores) and ``fuzz`` (many more examples), chosen with
``HYPOTHESIS_PROFILE=fuzz``. With ``FLAPMAV_PROPERTY_CSV=<path>``, the session ends by
writing ``entry_point,test,examples,failures``, one row per property test (the reliability page's
"property-test examples run per entry point")."""

from __future__ import annotations

import csv
import functools
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings
from hypothesis.errors import Frozen, StopTest, UnsatisfiedAssumption

_CONTROL = (StopTest, Frozen, UnsatisfiedAssumption)

_RELAXED = [
    HealthCheck.too_slow,
    HealthCheck.filter_too_much,
    HealthCheck.data_too_large,
    HealthCheck.large_base_example,
]
settings.register_profile("ci", max_examples=100, deadline=None, suppress_health_check=_RELAXED, print_blob=True)
settings.register_profile("fuzz", max_examples=2000, deadline=None, suppress_health_check=_RELAXED, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


#: Scales an expensive test's example count down from the profile's (a flight, a CLI run).
def scaled(fraction: float) -> settings:
    """The loaded profile with ``fraction`` of its examples (at least 5)."""
    return settings(max_examples=max(5, int(settings().max_examples * fraction)))


# nodeid -> [entry_point, examples, failures]
_COUNTS: dict[str, list[Any]] = {}
_CURRENT: dict[str, str] = {"nodeid": "?"}


def counted(entry_point: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Counts the examples a property test runs (every call of its body: explicit examples,
    generated ones and the replays of shrinking), and those that failed (raised), under its
    pytest node id. Goes between ``@given`` and the function, so that every example
    (explicit ones, generated ones, shrinking) passes through it."""

    def wrap(f: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(f)
        def run(*args: Any, **kwargs: Any) -> Any:
            row = _COUNTS.setdefault(_CURRENT["nodeid"], [entry_point, 0, 0])
            row[1] += 1
            try:
                return f(*args, **kwargs)
            except _CONTROL:  # hypothesis's own control flow (a draw past the data's end, assume())
                raise
            except BaseException:  # PyO3's PanicException derives from BaseException
                row[2] += 1
                raise

        return run

    return wrap


@pytest.fixture(autouse=True)
def _property_node(request: pytest.FixtureRequest) -> Any:
    _CURRENT["nodeid"] = request.node.nodeid
    yield
    _CURRENT["nodeid"] = "?"


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    path = os.environ.get("FLAPMAV_PROPERTY_CSV")
    if not path or not _COUNTS:
        return
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["entry_point", "test", "examples", "failures"])
        for nodeid, (entry, examples, failures) in sorted(_COUNTS.items(), key=lambda kv: (kv[1][0], kv[0])):
            w.writerow([entry, nodeid, examples, failures])
