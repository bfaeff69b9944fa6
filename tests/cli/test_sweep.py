"""``flapmav sweep`` (flapmav_env.cli.sweep), run as a user runs it."""

import csv

import pytest

import flapmav_env as fm

W = fm.Params().weight_N


def test_sweep_writes_csv_and_plots(tmp_path, cli):
    r = cli("sweep", "--out", str(tmp_path), "--n-krot", "7", "--n-psi0", "5", "--quiet")
    with (tmp_path / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 35
    assert {"krot", "psi0_deg", "lift_bw", "thrust_bw", "lateral_bw"} <= set(rows[0])
    row = rows[17]  # the middle of the grid: psi0 = 0
    assert float(row["psi0_deg"]) == 0.0
    direct = fm.stroke_average(float(row["krot"])).lift_N / W
    assert float(row["lift_bw"]) == pytest.approx(direct, abs=1e-8)
    for name in ("sweep_heatmaps.png", "sweep_sections.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sweep.csv" in r.stdout


def test_sweep_refuses_a_bad_grid(tmp_path, cli):
    r = cli("sweep", "--out", str(tmp_path), "--n-krot", "1", check=False)
    assert r.returncode == 2 and "n_krot = 1 is outside the allowed range [2, 2001]" in r.stderr
