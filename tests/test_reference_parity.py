"""The Rust stroke averages against the independent reference integration (tests/reference.py).

Tolerance: each averaged force agrees within 1e-4 relative to the reference value, with
the relative error of a force near zero (thrust at psi0 = 0) taken against 0.01 bw; the
stroke power within 1e-4 relative. Pitch extremes (sampled at the substeps in Rust)
within 0.01 deg.
"""

import math

import numpy as np
import pytest

import flapmav_env as fm
import reference

REL_TOL = 1e-4
WEIGHT = fm.Params().weight_N

CASES = [
    # krot (N*m/rad), psi0 (deg), bias (deg), split
    (1.0e-3, 0.0, 0.0, 0.5),
    (1.5e-3, 0.0, 0.0, 0.5),
    (4.0e-3, -10.0, 0.0, 0.5),
    (2.0e-2, 15.0, 0.0, 0.5),
    (5.0e-3, 0.0, 10.0, 0.4),
    (3.0e-3, 5.0, 0.0, 0.6),
    (2.0e-2, 0.0, 0.0, 0.3),
    (8.0e-4, -20.0, -5.0, 0.45),
]


@pytest.mark.parametrize("krot, psi0_deg, bias_deg, split", CASES)
def test_rust_matches_the_reference_integration(krot, psi0_deg, bias_deg, split):
    kw = dict(bias=math.radians(bias_deg), split=split)
    fast = fm.stroke_average(krot, math.radians(psi0_deg), **kw)
    ref = reference.stroke_average(krot, math.radians(psi0_deg), **kw)
    for name in ("lift_N", "thrust_N", "lateral_N"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert abs(a - b) <= REL_TOL * max(abs(b), 0.01 * WEIGHT), (name, a, b)
    assert fast.stroke_power_W == pytest.approx(ref.stroke_power_W, rel=REL_TOL)
    assert math.degrees(abs(fast.pitch_min - ref.pitch_min)) < 0.01
    assert math.degrees(abs(fast.pitch_max - ref.pitch_max)) < 0.01


def test_batch_equals_single_calls_bit_for_bit():
    krot = np.array([c[0] for c in CASES])
    psi0 = np.radians([c[1] for c in CASES])
    for threads in (1, 2, 0):
        out = fm.stroke_average_batch(krot, psi0, threads=threads)
        for i, (k, p0) in enumerate(zip(krot, psi0)):
            one = fm.stroke_average(k, p0)
            assert out["lift_N"][i] == one.lift_N and out["stroke_power_W"][i] == one.stroke_power_W


def test_batch_refuses_bad_input():
    with pytest.raises(ValueError, match="differ in length"):
        fm.stroke_average_batch(np.ones(3) * 1e-3, np.zeros(2))
    with pytest.raises(ValueError, match=r"krot = NaN"):
        fm.stroke_average_batch(np.array([1e-3, np.nan]), np.zeros(2))
