"""The physics of the extension (flapmav_env._core): what the model must reproduce
(MODEL.md §5, hover, body fixed, one wing: stroke_average, stroke_average_batch, trim), its
parity with the independent reference integration (tests/reference.py), and the vehicle
stepper's fast path against its plain path.

Parity tolerance: each averaged force agrees within 1e-4 relative to the reference value,
with the relative error of a force near zero (thrust at psi0 = 0) taken against 0.01 bw;
the stroke power within 1e-4 relative. Pitch extremes (sampled at the substeps in Rust)
within 0.01 deg. These parity tests run the extension at ``FINE`` = 160 substeps per
cycle, so that they hold the integrator to the reference; what the default substeps give
is the accuracy table's business (``flapmav bench-throughput``, and the Rust tests of the
default's errors).
"""

import math

import numpy as np
import pytest
import reference

import flapmav_env as fm
from flapmav_env import _core

P = fm.Params()
W = P.weight_N
FINE = fm.Params(substeps_per_cycle=160)


def lift_bw(krot, psi0=0.0, **kw):
    return fm.stroke_average(krot, psi0, **kw).lift_N / W


def test_lift_at_1_5e_3_is_the_thesis_value_within_half_a_percent():
    # Thesis Fig. 5.2: 0.7252 bw per wing; the model gives 0.7282 (MODEL.md §5: 0.728).
    assert lift_bw(1.5e-3) == pytest.approx(0.7252, rel=0.005)
    assert lift_bw(1.5e-3) == pytest.approx(0.7282, abs=1e-4)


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
    # Thesis Fig. 5.11: "about 0.25 bw"; the model gives 0.28.
    assert early.thrust_N / W == pytest.approx(0.25, rel=0.15)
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


# Parity with the reference integration.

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
    fast = fm.stroke_average(krot, math.radians(psi0_deg), params=FINE, **kw)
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


# The vehicle stepper: fast (lane) path against the plain path.


def test_the_fast_path_equals_the_plain_path_on_any_thread_count_and_batch_size(perturbed_states):
    k = fm.trim().k_op
    cmd = dict(krot=k, psi0=-0.05, omega=fm.Params().stroke_omega, split=0.5, bias=0.0)
    states = perturbed_states(19, seed=1)

    def run(s, threads, plain=False):
        s = s.copy()
        _core.time_step_batch(s, cycles=2, threads=threads, params=None, plain=plain, **cmd)
        return s

    fast = run(states, 1)
    for threads in (2, 3):  # bit for bit on any thread count
        np.testing.assert_array_equal(run(states, threads), fast)
    # Vehicle by vehicle (batch size 1): bit for bit. Against the plain path: within 1e-12.
    one_by_one = np.vstack([run(states[i : i + 1], 1) for i in range(19)])
    np.testing.assert_array_equal(one_by_one, fast)
    np.testing.assert_allclose(run(states, 2, plain=True), fast, rtol=1e-12, atol=1e-15)


def test_the_impedance_power_has_all_three_terms_of_model_4():
    """The vehicle's impedance energy over a cycle in which both filters move (a 0.3 decade
    softening and a 0.2 rad step of psi0) equals an independent integration of |P_IM| with
    its three terms (MODEL.md §4), and each term changes it far beyond the tolerance, so that
    dropping any one of them fails this test. The stroke energy is checked alongside."""
    at = {f["name"]: f["start"] for f in _core.STATE_FIELDS}
    k = fm.trim().k_op
    state = _core.hover_start()[None, :].copy()
    wing = state[0, at["wing_r"] : at["wing_r"] + 4]
    start = (wing[0], wing[1], math.log10(k) - 0.3, 0.0)
    for side in ("wing_r", "wing_l"):
        state[0, at[side] + 2 : at[side] + 4] = start[2:]
    state[0, at["energy_stroke_J"]] = state[0, at["energy_impedance_J"]] = 0.0
    command = dict(krot=k, psi0=0.2, omega=fm.Params().stroke_omega, split=0.5, bias=0.0)
    _core.time_step_batch(state, cycles=1, threads=1, params=FINE, plain=False, **command)
    # Both wings alike: each spends half.
    e_stroke, e_imp = state[0, at["energy_stroke_J"]] / 2, state[0, at["energy_impedance_J"]] / 2
    ref_stroke, ref_imp = reference.wing_cycle_energies(k, 0.2, start)
    assert e_imp == pytest.approx(ref_imp, rel=1e-6)
    assert e_stroke == pytest.approx(ref_stroke, rel=1e-4)
    for dropped in range(3):
        terms = tuple(i != dropped for i in range(3))
        _, without = reference.wing_cycle_energies(k, 0.2, start, terms=terms)
        assert abs(without / ref_imp - 1) > 0.05, f"term {dropped + 1} of P_IM barely counts here"


def test_the_angle_of_attack_range_follows_the_pitch():
    # §2.2, hover airflow: alpha = pi/2 + s psi. The wing pitches against its motion, so
    # alpha dips to pi/2 - max |psi| and never exceeds pi/2 + max |psi|.
    a = fm.stroke_average(fm.trim().k_op)
    assert a.alpha_min == pytest.approx(math.pi / 2 - a.pitch_max, abs=1e-3)
    assert a.alpha_min < a.alpha_max <= math.pi / 2 + a.pitch_max


def test_a_spring_gain_is_a_stiffer_joint_than_commanded():
    # §2.4: the joint exerts k_rot_gain * k_rot, so a gain of 1.2 at k flies as 1.2 k does.
    k = 3e-3
    stiff = fm.stroke_average(k, 0.1, params=fm.Params(k_rot_gain=1.2))
    plain = fm.stroke_average(1.2 * k, 0.1)
    for field in ("lift_N", "thrust_N", "stroke_power_W"):
        assert getattr(stiff, field) == pytest.approx(getattr(plain, field), rel=1e-9), field
    assert stiff.lift_N != fm.stroke_average(k, 0.1).lift_N
