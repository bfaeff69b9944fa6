"""One wing over one cycle, sample by sample (flapmav_env.study.wing_cycle): its cycle means
are the core's stroke averages, and its curves have the mirror symmetry of hover airflow."""

import math

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.study.wing_cycle import wing_cycle


@pytest.mark.parametrize("psi0_deg", [0.0, 20.0, -20.0])
def test_the_cycle_means_are_the_cores_stroke_averages(psi0_deg):
    c = wing_cycle(1.5e-3, math.radians(psi0_deg))
    a = fm.stroke_average(1.5e-3, math.radians(psi0_deg))
    w = fm.Params().weight_N
    assert c.mean("lift_N") == pytest.approx(a.lift_N, rel=1e-5)
    assert c.mean("thrust_N") == pytest.approx(a.thrust_N, abs=1e-5 * w)
    # The core samples the pitch at its 70 substeps, this at 1200: the extremes within 0.1°.
    assert math.degrees(c.psi.min()) == pytest.approx(math.degrees(a.pitch_min), abs=0.1)
    assert math.degrees(c.psi.max()) == pytest.approx(math.degrees(a.pitch_max), abs=0.1)


def test_plus_and_minus_psi0_mirror_each_other_half_a_cycle_apart():
    plus, minus = wing_cycle(1.5e-3, math.radians(20)), wing_cycle(1.5e-3, math.radians(-20))
    n = (len(plus.t_s) - 1) // 2  # the backstroke's samples; the forestroke's start at n
    # psi(t + T/2) at -psi0 is -psi(t) at +psi0 (delta = 0.5): the half-strokes swap.
    assert np.allclose(minus.psi[n : 2 * n], -plus.psi[:n], atol=1e-9)
    assert np.allclose(minus.lift_N[n : 2 * n], plus.lift_N[:n], atol=1e-12)
    assert np.allclose(minus.thrust_N[n : 2 * n], -plus.thrust_N[:n], atol=1e-12)


def test_bad_input_is_refused_by_name():
    with pytest.raises(ValueError, match="krot = -1"):
        wing_cycle(-1.0)
    with pytest.raises(ValueError, match="psi0 = 2"):
        wing_cycle(1.5e-3, 2.0)
    with pytest.raises(ValueError, match="substeps = 2"):
        wing_cycle(1.5e-3, substeps=2)
