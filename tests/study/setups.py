"""What the tests of the studies' setups share: the probes of a range, as the core's field
table writes it (``SysidSetup.fields()``, ``CouplingSetup.fields()``)."""

import math
import re

import pytest


def bound_cases(text: str) -> list[tuple[float | int, bool]]:
    """(value, accepted) at and just past each bound of the range ``text``: an included bound
    is accepted and the next value outside it refused; an excluded bound is refused and a
    value just inside it accepted."""
    m = re.fullmatch(r"whole numbers in \[(\d+), (\d+)\]", text)
    if m:
        lo, hi = int(m[1]), int(m[2])
        return [(lo, True), (hi, True), (lo - 1, False), (hi + 1, False)]
    m = re.fullmatch(r"([\[(])([^,]+), ([^\])]+)([\])])", text)
    assert m, text
    lo, hi = float(m[2]), float(m[3])
    cases: list[tuple[float | int, bool]] = []
    for bound, included, outward in ((lo, m[1] == "[", -math.inf), (hi, m[4] == "]", math.inf)):
        if math.isinf(bound):
            continue
        inside = bound - math.copysign(max(abs(bound), 1.0) * 1e-12, outward)
        cases += (
            [(bound, included), (math.nextafter(bound, outward), False)]
            if included
            else [(bound, False), (inside, True)]
        )
    return cases


def check_ranges(cls, context: dict[str, dict] | None = None) -> int:
    """Every field of ``cls`` (a setup class): each probe of its range is accepted or refused
    as it should be, a refusal naming the field, the value and the range; NaN is refused.
    ``context`` gives, per field, other settings that keep the rules between fields out of
    the way. Returns the number of probes."""
    probes = 0
    for f in cls.fields():
        name, rng = f["name"], f["range"]
        extra = (context or {}).get(name, {})
        for value, accepted in bound_cases(rng):
            probes += 1
            if accepted:
                setup = cls(**extra, **{name: value})
                assert getattr(setup, name) == value, (name, value)
                continue
            with pytest.raises(ValueError) as e:
                cls(**extra, **{name: value})
            message = str(e.value)
            assert re.match(rf"{name} = {re.escape(repr(value))}(\.0)?[ :]", message), message
            assert rng in message and "allowed range" in message, message
        with pytest.raises(ValueError, match=rf"^{name} = NaN"):
            cls(**{name: math.nan})
    return probes
