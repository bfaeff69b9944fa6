"""``flapmav sweep`` (flapmav_env.cli.sweep), run as a user runs it."""

import csv

import pytest

import flapmav_env as fm

W = fm.Params().weight_N


def test_sweep_writes_csv_and_plots(tmp_path, cli):
    r = cli(
        "sweep",
        "--out",
        str(tmp_path),
        "--n-krot",
        "7",
        "--n-psi0",
        "5",
        "--n-frequency",
        "3",
        "--n-split",
        "4",
        "--quiet",
    )
    with (tmp_path / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 35
    assert {"krot", "psi0_deg", "lift_bw", "thrust_bw", "lateral_bw"} <= set(rows[0])
    row = rows[17]  # the middle of the grid: psi0 = 0
    assert float(row["psi0_deg"]) == 0.0
    direct = fm.stroke_average(float(row["krot"])).lift_N / W
    assert float(row["lift_bw"]) == pytest.approx(direct, abs=1e-8)
    for name in (
        "sweep_heatmaps.png",
        "sweep_sections.png",
        "sweep_scfm_heatmaps.png",
        "sweep_scfm_sections.png",
        "sweep_power.png",
    ):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sweep.csv" in r.stdout
    with (tmp_path / "sweep_scfm.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 12
    with (tmp_path / "force_costs.csv").open() as fh:
        costs = list(csv.DictReader(fh))
    assert [(c["method"], c["force"]) for c in costs] == [
        ("MIM", "lift"),
        ("MIM", "thrust"),
        ("SCFM", "lift"),
        ("SCFM", "thrust"),
    ]
    assert (tmp_path / "force_costs.md").read_text().startswith("| method | force |")


def test_sweep_refuses_a_bad_grid(tmp_path, cli):
    r = cli("sweep", "--out", str(tmp_path), "--n-krot", "1", check=False)
    assert r.returncode == 2 and "n_krot = 1 is outside the allowed range [2, 2001]" in r.stderr


def test_sweep_refuses_a_bad_scfm_grid(tmp_path, cli):
    r = cli("sweep", "--out", str(tmp_path), "--split-max", "1.0", check=False)
    assert r.returncode == 2 and "split_max = 1.0 must satisfy 0 < split_min < split_max < 1" in r.stderr
