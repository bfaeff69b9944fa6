"""flapmav_env.study.sysid: the identification code recovers a known linear system; on the
wing, its low-frequency gains are the static maps' slopes, and its phase shows the 10 Hz
impedance filter when it is in the loop and not when it is bypassed."""

import math

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env import _core
from flapmav_env.study import sysid

from .setups import check_ranges

SMALL = sysid.SysidSetup(period_cycles=400, periods=2, lines=12, f_min_hz=0.2, settle_cycles=20)


def periodic_response(u: np.ndarray, gain) -> np.ndarray:
    """The periodic steady state of a linear system G(f) driven by the periodic ``u``
    (one period per row), computed line by line in the frequency domain."""
    spectrum = np.fft.rfft(u, axis=1)
    f = np.fft.rfftfreq(u.shape[1], d=1.0)  # in cycles per sample; scaled by the caller
    return np.fft.irfft(spectrum * gain(f), n=u.shape[1], axis=1)


def test_a_known_linear_system_is_recovered():
    params = fm.Params()
    d = sysid.design(SMALL, params)
    cycle_s = 2 * math.pi / params.stroke_omega
    n, m = SMALL.period_cycles, SMALL.periods
    t = np.arange(n * m) * cycle_s
    u_k = sum(a * np.sin(2 * math.pi * f * t + p) for a, f, p in d.delta_k)
    u_p = sum(a * np.sin(2 * math.pi * f * t + p) for a, f, p in d.psi0)
    k, tau, k_rate = -0.7, 0.012, 0.004

    def system(f_per_sample):
        s = 2j * math.pi * f_per_sample / cycle_s
        return (k + k_rate * s) / (tau * s + 1)

    weight = params.weight_N
    lift = periodic_response(u_k.reshape(m, n), system).ravel() * weight
    thrust = (
        periodic_response(u_p.reshape(m, n), lambda f: 0.5 / (0.03 * 2j * math.pi * f / cycle_s + 1)).ravel() * weight
    )
    record = {"delta_k": u_k, "psi0": u_p, "lift_N": lift, "thrust_N": thrust}
    est = sysid.etfe(record, SMALL, d, params)
    f = est["G_ZK"]["frequency_hz"]
    assert np.allclose(est["G_ZK"]["gain"], system(f * cycle_s), rtol=1e-9, atol=1e-12)
    assert np.allclose(est["G_ZK"]["coherence"], 1.0, atol=1e-9)
    assert np.abs(est["dZ_Psi"]["gain"]).max() < 1e-12  # lift does not see psi0 in this system
    fit = sysid.fit_model(f, est["G_ZK"]["gain"])
    assert fit["gain_bw"] == pytest.approx(k, rel=1e-6) and fit["tau_s"] == pytest.approx(tau, rel=1e-4)
    assert fit["rate_gain_bw_s"] == pytest.approx(k_rate, rel=1e-4) and fit["fit_error_percent"] < 1e-4
    thrust_fit = sysid.fit_model(est["G_XPsi"]["frequency_hz"], est["G_XPsi"]["gain"])
    assert thrust_fit["corner_hz"] == pytest.approx(1 / (2 * math.pi * 0.03), rel=1e-4)


def test_the_design_keeps_the_limits_and_the_lines_apart():
    params = fm.Params()
    d = sysid.design(sysid.SysidSetup(), params)
    assert set(d.delta_k_lines % 4) == {1} and set(d.psi0_lines % 4) == {3}
    both = np.concatenate([d.delta_k_lines, d.psi0_lines])
    products = {abs(a + s * b) for a in both for b in both for s in (1, -1)}
    assert not products & set(both)  # no second-order product falls on an excited line
    t = np.linspace(0, d.period_s, 200_001)
    for sines, limit in ((d.delta_k, 0.05), (d.psi0, 0.1)):
        signal = sum(a * np.sin(2 * math.pi * f * t + p) for a, f, p in sines)
        assert np.abs(signal).max() < limit
    assert d.delta_k[:, 1].max() < params.stroke_omega / (4 * math.pi)  # below the per-cycle Nyquist


@pytest.fixture(scope="module")
def identified():
    return sysid.identify(SMALL, fm.Params())


def test_low_frequency_gains_are_the_static_slopes(identified):
    lines, models = identified
    static = sysid.static_slopes(fm.Params())
    for channel in ("G_ZK", "G_XPsi"):
        for filt in ("on", "bypassed"):
            lowest = min(
                (r for r in lines if r["channel"] == channel and r["filter"] == filt), key=lambda r: r["frequency_hz"]
            )
            assert lowest["real_bw"] == pytest.approx(static[channel], rel=0.05), (channel, filt)
            model = next(m for m in models if m["channel"] == channel and m["filter"] == filt)
            assert model["gain_vs_static"] == pytest.approx(1.0, abs=0.05)


def test_the_phase_shows_the_filter_in_the_loop_and_not_around_it(identified):
    lines, models = identified
    cutoff = fm.Params().impedance_filter_hz
    for channel in ("G_ZK", "G_XPsi"):
        on = {
            round(r["frequency_hz"], 9): complex(r["real_bw"], r["imag_bw"])
            for r in lines
            if r["channel"] == channel and r["filter"] == "on"
        }
        off = {
            round(r["frequency_hz"], 9): complex(r["real_bw"], r["imag_bw"])
            for r in lines
            if r["channel"] == channel and r["filter"] == "bypassed"
        }
        for f in on:
            lag = math.degrees(np.angle(on[f] / off[f]))
            assert lag == pytest.approx(-math.degrees(math.atan(f / cutoff)), abs=1.0), (channel, f)
    corner = {m["filter"]: m["corner_hz"] for m in models if m["channel"] == "G_ZK"}
    assert corner["on"] == pytest.approx(cutoff, rel=0.1) and corner["bypassed"] > 10 * cutoff


def test_static_slopes_are_central_differences_of_the_stroke_averages():
    k_op, w = fm.trim().k_op, fm.Params().weight_N
    slopes = sysid.static_slopes(fm.Params(), h=1e-3)
    up, down = fm.stroke_average(k_op * 10**1e-3), fm.stroke_average(k_op * 10**-1e-3)
    assert slopes["G_ZK"] == pytest.approx((up.lift_N - down.lift_N) / (2e-3 * w), rel=1e-12)
    assert abs(slopes["dZ_Psi"]) < 1e-9  # lift is even in psi0


#: The setup's fields and their allowed ranges, as the core's table must give them.
RANGES = {
    "delta_k_amplitude": "(0, 0.05)",
    "psi0_amplitude": "(0, 0.1)",
    "f_min_hz": "(0, inf)",
    "f_max_hz": "(0, inf)",
    "period_cycles": "whole numbers in [64, 10000]",
    "periods": "whole numbers in [2, 1000]",
    "lines": "whole numbers in [2, 100]",
    "settle_cycles": "whole numbers in [0, 10000]",
    "seed": "whole numbers in [0, 4294967295]",
}


def test_the_setup_is_the_cores_with_its_defaults():
    table = _core.SysidSetup.fields()
    assert {f["name"]: f["range"] for f in table} == RANGES and all(f["doc"] and f["unit"] for f in table)
    setup = sysid.SysidSetup()
    assert isinstance(setup, _core.SysidSetup) and setup == _core.SysidSetup()
    assert setup.to_dict() == {f["name"]: f["default"] for f in table}
    for f in table:
        assert getattr(setup, f["name"]) == f["default"] and type(getattr(setup, f["name"])) is type(f["default"])
    assert repr(sysid.SysidSetup(lines=4)) == "SysidSetup(lines=4)"
    changed = SMALL.replace(seed=3)
    assert type(changed) is sysid.SysidSetup and changed.seed == 3 and changed.lines == SMALL.lines
    with pytest.raises(AttributeError):
        setup.lines = 3  # immutable, as the dataclass was


def test_every_range_is_enforced():
    assert (
        check_ranges(sysid.SysidSetup, {"f_max_hz": {"f_min_hz": 1e-13}, "periods": {"period_cycles": 64}}) == 32
    )  # 4 a bounded range, 2 a half-line


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(delta_k_amplitude=0.05), "delta_k_amplitude = 0.05 is outside the allowed range (0, 0.05)"),
        (
            dict(psi0_amplitude=0.2),
            "psi0_amplitude = 0.2 rad (11.459156 deg) is outside the allowed range (0, 0.1) rad",
        ),
        (dict(f_min_hz=5.0, f_max_hz=2.0), "f_min_hz = 5.0 Hz is outside the allowed range (0, f_max_hz = 2.0) Hz"),
        (dict(f_min_hz=2.0, f_max_hz=2.0), "f_min_hz = 2.0 Hz is outside the allowed range (0, f_max_hz = 2.0) Hz"),
        (dict(periods=1), "periods = 1.0 is outside the allowed range whole numbers in [2, 1000]"),
        (
            dict(lines=2.5),
            "lines = 2.5: invalid type: floating point `2.5`, expected u32; the allowed range is whole numbers in [2, 100]",
        ),
        (
            dict(periods=101),
            "periods * period_cycles = 101 * 1000 = 101000 recorded cycles is outside the allowed range [128, 100000]",
        ),
        (dict(line=3), 'unknown sysid setting "line"; the sysid settings are: delta_k_amplitude, psi0_amplitude,'),
    ],
)
def test_a_bad_setup_is_refused_by_name(kwargs, needle):
    with pytest.raises(ValueError) as e:
        sysid.SysidSetup(**kwargs)
    assert needle in str(e.value)


def test_the_core_refuses_commands_past_their_range():
    with pytest.raises(ValueError, match="psi0: the sines' amplitudes add up to 2"):
        fm._core.cycle_response(
            fm.trim().k_op, cycles=2, filter=True, moving=False, psi0_sines=np.array([[2.0, 1.0, 0.0]])
        )
    with pytest.raises(ValueError, match="3 columns"):
        fm._core.cycle_response(fm.trim().k_op, cycles=2, filter=True, moving=False, delta_k=np.zeros((2, 2)))


def test_lines_past_half_the_stroke_frequency_are_refused():
    with pytest.raises(ValueError, match=r"f_max_hz = 13.0 must be below 12.5 Hz, half the stroke frequency"):
        sysid.design(sysid.SysidSetup(f_max_hz=13.0), fm.Params())
