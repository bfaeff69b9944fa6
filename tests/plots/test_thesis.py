"""The picture of flapmav thesis (flapmav_env.plots.thesis): one wing over one cycle."""

import math

import pytest

import flapmav_env as fm
from flapmav_env.plots.thesis import plot_wing_cycles
from flapmav_env.study.wing_cycle import wing_cycle


def test_the_wing_cycles_are_drawn(tmp_path):
    cycles = {
        "0": wing_cycle(1.5e-3, substeps=100),
        "-20": wing_cycle(1.5e-3, math.radians(-20), substeps=100),
    }
    path = plot_wing_cycles(cycles, fm.Params().weight_N, tmp_path / "c.png", "title")
    assert path.stat().st_size > 10_000
    with pytest.raises(ValueError, match="cycles is empty"):
        plot_wing_cycles({}, 1.0, tmp_path / "d.png")
