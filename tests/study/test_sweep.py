"""The force sweep as data (flapmav_env.study.sweep): the grid, its stroke averages, the
cross-sections through hover and sweep.csv."""

import csv
import math

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.study.sweep import (
    ScfmGrid,
    SweepGrid,
    compute_grid,
    compute_scfm_grid,
    cross_sections,
    force_costs,
    force_costs_markdown,
    scfm_sections,
    write_scfm_csv,
    write_sweep_csv,
)

W = fm.Params().weight_N


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(log10_krot_min=-1.0, log10_krot_max=-2.0), "log10_krot_min = -1.0 must be below log10_krot_max = -2.0"),
        (dict(n_krot=1), "n_krot = 1 is outside the allowed range [2, 2001]"),
        (dict(n_psi0=2002), "n_psi0 = 2002 is outside the allowed range [2, 2001]"),
        (dict(psi0_max_deg=90.0), "psi0_max_deg = 90.0 is outside the allowed range (0, 90) deg"),
    ],
)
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


def test_a_non_finite_point_never_reaches_the_sweep_table(tmp_path):
    grid = SweepGrid(n_krot=3, n_psi0=2)
    data = compute_grid(fm.Params(), grid, progress=False)
    data["stroke_power_W"][1, 2] = math.nan
    with pytest.raises(ValueError, match=r"stroke_power_W = nan at grid point \(1, 2\) is not finite"):
        write_sweep_csv(tmp_path / "sweep.csv", grid, data, W)


def test_sweep_csv_is_one_row_per_grid_point_in_body_weights(tmp_path):
    grid = SweepGrid(n_krot=3, n_psi0=2)
    data = compute_grid(fm.Params(), grid, progress=False)
    path = write_sweep_csv(tmp_path / "sub" / "sweep.csv", grid, data, W)
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [
        "krot",
        "log10_krot",
        "psi0_deg",
        "lift_bw",
        "thrust_bw",
        "lateral_bw",
        "stroke_power_W",
        "impedance_power_W",
    ]
    assert len(rows) == 6 and rows[0]["psi0_deg"] == "-40.000000" and rows[3]["psi0_deg"] == "40.000000"
    assert rows[4]["krot"] == f"{10.0 ** grid.log10_krot()[1]:.6e}" and rows[4]["log10_krot"] == "-2.250000"
    assert float(rows[4]["lift_bw"]) == pytest.approx(data["lift_N"][1, 1] / W, abs=1e-8)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (
            dict(frequency_hz_min=30.0, frequency_hz_max=20.0),
            "frequency_hz_min = 30.0 must be in (0, frequency_hz_max = 20.0) Hz",
        ),
        (dict(split_min=0.0), "split_min = 0.0 and split_max = 0.7 must satisfy 0 < split_min < split_max < 1"),
        (dict(n_split=1), "n_split = 1 is outside the allowed range [2, 2001]"),
    ],
)
def test_a_bad_scfm_grid_is_refused_by_name(kwargs, needle):
    with pytest.raises(ValueError) as e:
        ScfmGrid(**kwargs)
    assert needle in str(e.value)


def test_the_scfm_plane_is_the_stroke_averages_at_k_op_one_row_per_split():
    grid = ScfmGrid(n_frequency=3, n_split=4)
    data = compute_scfm_grid(fm.Params(), grid, progress=False)
    assert data["lift_N"].shape == (4, 3)
    one = fm.stroke_average(fm.trim().k_op, 0.0, omega=2 * math.pi * grid.frequency_hz()[2], split=grid.split()[1])
    assert data["lift_N"][1, 2] == one.lift_N and data["thrust_N"][1, 2] == one.thrust_N
    assert data["stroke_power_W"][1, 2] == one.stroke_power_W
    assert (data["impedance_power_W"] == 0.0).all()  # a held command: P_IM is driven by its rates alone


def test_the_scfm_sections_go_through_hover():
    s = scfm_sections(fm.Params(), ScfmGrid())
    assert s.frequency_hz.shape == (201,) and s.split.shape == (161,)
    mid = int(np.argmin(np.abs(s.frequency_hz - s.frequency_hz0)))
    assert s.frequency_hz[mid] == pytest.approx(25.0)
    assert s.along_frequency["lift_N"][mid] / W == pytest.approx(0.5, abs=1e-9)
    assert np.all(np.diff(s.along_frequency["lift_N"]) > 0)  # more lift with a faster stroke
    shorter_down = s.split < 0.5
    assert np.all(s.along_split["thrust_N"][shorter_down] > 0)  # MODEL.md §5: delta < 0.5 thrusts forward


def test_scfm_csv_is_one_row_per_point(tmp_path):
    grid = ScfmGrid(n_frequency=2, n_split=3)
    data = compute_scfm_grid(fm.Params(), grid, progress=False)
    with write_scfm_csv(tmp_path / "s.csv", grid, data, W).open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [
        "frequency_hz",
        "omega",
        "split",
        "lift_bw",
        "thrust_bw",
        "lateral_bw",
        "stroke_power_W",
        "impedance_power_W",
    ]
    assert len(rows) == 6 and rows[1]["frequency_hz"] == "32.000000" and rows[2]["split"] == "0.500000"
    assert float(rows[3]["thrust_bw"]) == pytest.approx(data["thrust_N"][1, 1] / W, abs=1e-8)


def test_force_costs_are_the_slopes_and_steps_they_say():
    params = fm.Params()
    rows = {(r["method"], r["force"]): r for r in force_costs(params, step_bw=0.05)}
    k_op, weight = fm.trim().k_op, params.weight_N
    for r in rows.values():
        assert r["marginal_cost_W_per_N"] == r["power_slope_W"] / r["force_slope_N"]
        assert r["force_slope_N"] != 0  # every input moves its force at hover
    # The step found is the step asked for: redo it by hand for each input.
    base = fm.stroke_average(k_op, 0.0)
    stepped = {
        ("MIM", "lift"): fm.stroke_average(k_op * 10 ** rows["MIM", "lift"]["input_step"], 0.0),
        ("MIM", "thrust"): fm.stroke_average(k_op, rows["MIM", "thrust"]["input_step"]),
        ("SCFM", "lift"): fm.stroke_average(k_op, 0.0, omega=params.stroke_omega + rows["SCFM", "lift"]["input_step"]),
        ("SCFM", "thrust"): fm.stroke_average(
            k_op, 0.0, split=params.stroke_split + rows["SCFM", "thrust"]["input_step"]
        ),
    }
    for key, a in stepped.items():
        force = "lift_N" if key[1] == "lift" else "thrust_N"
        assert (getattr(a, force) - getattr(base, force)) / weight == pytest.approx(0.05, rel=1e-6)
        assert rows[key]["power_step_W"] == pytest.approx(a.stroke_power_W - base.stroke_power_W, abs=1e-12)
    # The stroke power is even in psi0 (the thrust odd): the first newton of MIM thrust is free.
    assert abs(rows["MIM", "thrust"]["power_slope_W"]) < 1e-9
    assert rows["SCFM", "lift"]["marginal_cost_W_per_N"] > 0  # a faster stroke costs power
    table = force_costs_markdown(list(rows.values()), base.stroke_power_W)
    assert "| MIM | thrust | psi0 | 0.000 |" in table and "-0.000" not in table


def test_force_costs_refuse_a_bad_step():
    with pytest.raises(ValueError, match=r"step_bw = 0.6 is outside the allowed range \(0, 0.5\) bw"):
        force_costs(fm.Params(), step_bw=0.6)
