"""The force sweep as data (flapmav_env.sweep): the grid, its stroke averages, the
cross-sections through hover and sweep.csv."""

import csv
import math

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.sweep import SweepGrid, compute_grid, cross_sections, write_sweep_csv

W = fm.Params().weight_N


@pytest.mark.parametrize("kwargs, needle", [
    (dict(log10_krot_min=-1.0, log10_krot_max=-2.0), "log10_krot_min = -1.0 must be below log10_krot_max = -2.0"),
    (dict(n_krot=1), "n_krot = 1 is outside the allowed range [2, 2001]"),
    (dict(n_psi0=2002), "n_psi0 = 2002 is outside the allowed range [2, 2001]"),
    (dict(psi0_max_deg=90.0), "psi0_max_deg = 90.0 is outside the allowed range (0, 90) deg"),
])
def test_a_bad_grid_is_refused_by_name(kwargs, needle):
    with pytest.raises(ValueError) as e:
        SweepGrid(**kwargs)
    assert needle in str(e.value)


def test_the_grid_holds_the_stroke_averages_one_row_per_psi0():
    grid = SweepGrid(n_krot=4, n_psi0=3)
    data = compute_grid(fm.Params(), grid, progress=False)
    assert data["lift_N"].shape == (3, 4)
    krot = 10.0 ** grid.log10_krot()
    one = fm.stroke_average(krot[2], math.radians(grid.psi0_deg()[0]))
    assert data["lift_N"][0, 2] == one.lift_N and data["thrust_N"][0, 2] == one.thrust_N


def test_the_cross_sections_go_through_hover():
    s = cross_sections(fm.Params(), SweepGrid())
    assert s.k_op == fm.trim().k_op
    assert s.log10_krot.shape == (201,) and s.psi0_deg.shape == (161,)
    mid = 80  # psi0 = 0 on the 161 points
    assert s.psi0_deg[mid] == 0.0
    assert s.along_psi0["lift_N"][mid] / W == pytest.approx(0.5, abs=1e-9)  # one wing lifts half the body
    np.testing.assert_allclose(s.along_psi0["thrust_N"], -s.along_psi0["thrust_N"][::-1], atol=1e-12 * W)
    assert s.along_krot["lift_N"][0] == fm.stroke_average(10.0 ** s.log10_krot[0]).lift_N


def test_sweep_csv_is_one_row_per_grid_point_in_body_weights(tmp_path):
    grid = SweepGrid(n_krot=3, n_psi0=2)
    data = compute_grid(fm.Params(), grid, progress=False)
    path = write_sweep_csv(tmp_path / "sub" / "sweep.csv", grid, data, W)
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["krot", "log10_krot", "psi0_deg", "lift_bw", "thrust_bw", "lateral_bw", "stroke_power_W"]
    assert len(rows) == 6 and rows[0]["psi0_deg"] == "-40.000000" and rows[3]["psi0_deg"] == "40.000000"
    assert rows[4]["krot"] == f"{10.0 ** grid.log10_krot()[1]:.6e}" and rows[4]["log10_krot"] == "-2.250000"
    assert float(rows[4]["lift_bw"]) == pytest.approx(data["lift_N"][1, 1] / W, abs=1e-8)
