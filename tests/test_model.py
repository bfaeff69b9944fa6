"""What the model must reproduce (MODEL.md §5), hover, body fixed, one wing."""

import math

import numpy as np
import pytest

import flapmav_env as fm

P = fm.Params()
W = P.weight_N


def lift_bw(krot, psi0=0.0, **kw):
    return fm.stroke_average(krot, psi0, **kw).lift_N / W


def test_lift_at_1_5e_3_is_the_thesis_value_within_3_percent():
    # Thesis Fig. 5.2: 0.7252 bw per wing.
    assert lift_bw(1.5e-3) == pytest.approx(0.7252, rel=0.03)


def test_thrust_averages_to_zero_at_psi0_zero_and_lateral_does_not():
    a = fm.stroke_average(4e-3)
    assert abs(a.thrust_N) < 1e-12 * W
    assert a.lateral_N / W > 0.02


def test_lift_peaks_between_1_5e_3_and_1_8e_3_and_falls_on_both_sides():
    t = fm.trim()
    assert 1.5e-3 <= t.k_peak <= 1.8e-3
    assert lift_bw(0.8e-3) < t.peak_lift_N / W > lift_bw(4e-3)


def test_lift_is_nearly_linear_in_log10_krot_around_hover():
    k_op = fm.trim().k_op
    x = np.log10(k_op) + np.linspace(-0.15, 0.15, 7)
    lift = fm.stroke_average_batch(10.0**x, np.zeros_like(x))["lift_N"] / W
    slope, intercept = np.polyfit(x, lift, 1)
    assert slope < 0
    assert np.abs(lift - (slope * x + intercept)).max() < 0.03 * abs(slope) * 0.3


def test_psi0_sign_gives_thrust_symmetrically_and_nearly_linearly():
    k_op = fm.trim().k_op
    psi0 = np.radians(np.linspace(-5, 5, 11))
    thrust = fm.stroke_average_batch(np.full_like(psi0, k_op), psi0)["thrust_N"] / W
    assert thrust[0] > 0 > thrust[-1], "psi0 < 0 gives forward thrust"
    np.testing.assert_allclose(thrust, -thrust[::-1], atol=1e-12)
    slope = np.polyfit(psi0, thrust, 1)[0]
    assert np.abs(thrust - slope * psi0).max() < 0.02 * abs(thrust).max()


def test_split_below_half_gives_forward_thrust_and_a_little_more_lift():
    k_op = fm.trim().k_op
    hover = fm.stroke_average(k_op)
    early = fm.stroke_average(k_op, split=0.4)  # delta changed by 20 %
    assert 0.15 < early.thrust_N / W < 0.4, "about a quarter of a body weight"
    assert early.lift_N > hover.lift_N
    late = fm.stroke_average(k_op, split=0.6)
    assert late.thrust_N < 0


def test_k_op_is_computed_on_the_stiff_side():
    t = fm.trim()
    assert t.lift_N / W == pytest.approx(0.5, abs=1e-9)
    assert t.k_op > t.k_peak
    # A heavier vehicle needs a softer spring (closer to the peak).
    heavy = fm.trim(P.replace(m_body=4.4e-3))
    assert t.k_peak < heavy.k_op < t.k_op


def test_pitch_is_symmetric_in_hover():
    a = fm.stroke_average(fm.trim().k_op)
    assert a.pitch_min == pytest.approx(-a.pitch_max, rel=1e-9)
    assert 10 < math.degrees(a.pitch_max) < 60


def test_held_impedance_costs_no_actuator_power():
    assert fm.stroke_average(5e-3, 0.1).impedance_power_W == 0.0


def test_explicit_values_beyond_the_control_range_are_not_clamped():
    # The control range (k_rot in [2e-3, 2e-2]) limits controllers, not the model.
    assert lift_bw(5e-2) < lift_bw(2e-2)
    assert fm.stroke_average(4e-3, math.radians(35)).thrust_N < fm.stroke_average(4e-3, math.radians(20)).thrust_N


def test_the_trim_refuses_a_vehicle_too_heavy_to_hover():
    with pytest.raises(ValueError, match="no hover trim"):
        fm.trim(P.replace(m_body=0.05))
