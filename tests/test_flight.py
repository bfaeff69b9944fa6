"""Flights of the baseline controllers, through the Python API and the CLI."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.bench import markdown_table, run_bench
from flapmav_env.flight import CSV_COLUMNS, default_flight_config, fly


def cli(*args, check=True):
    r = subprocess.run([sys.executable, "-m", "flapmav_env", *args], capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr
    return r


@pytest.mark.parametrize("controller", ["mim", "scfm"])
def test_hover_holds_position_within_millimetres(controller):
    f = fly(controller, "hover", duration=4.0)
    assert not f.lost_control
    assert f.summary["max_error"] < 5e-3
    assert f.summary["final_speed"] < 1e-2


@pytest.mark.parametrize("controller", ["mim", "scfm"])
def test_equal_commands_keep_the_flight_mirror_symmetric(controller):
    h = fly(controller, "square").history
    for key in ("y", "vy", "roll", "yaw", "rate_x", "rate_z"):
        assert np.abs(h[key]).max() < 1e-12, key
    assert np.array_equal(h["cmd_krot_r"], h["cmd_krot_l"]) and np.array_equal(h["cmd_split_r"], h["cmd_split_l"])


def test_energy_is_positive_and_grows_with_time():
    f = fly("mim", "square")
    e = f.history["energy"]
    assert e[0] == 0.0 and np.all(np.diff(e) > 0)
    assert f.summary["energy"] == pytest.approx(f.summary["energy_stroke"] + f.history["energy_impedance"][-1], rel=1e-2)
    # SCFM holds the impedance: its energy is E_stroke alone (MODEL.md §4).
    s = fly("scfm", "square").summary
    assert s["energy"] == s["energy_stroke"]


def test_mim_tracks_a_climb_by_softening_the_spring():
    h = fly("mim", "line").history
    climbing = (h["t"] > 1.2) & (h["t"] < 1.8)
    assert h["cmd_krot_r"][climbing].min() < fm.trim().k_op
    assert np.all(h["cmd_krot_r"] >= fm.Params().krot_min)
    assert np.abs(h["cmd_psi0_r"]).max() <= fm.Params().psi0_max + 1e-15


def test_scfm_commands_stay_within_their_limits():
    cfg = default_flight_config()["scfm"]
    h = fly("scfm", "takeoff-descent").history
    assert h["cmd_omega"].min() >= cfg["omega_min"] and h["cmd_omega"].max() <= cfg["omega_max"]
    assert h["cmd_split_r"].min() >= cfg["split_min"] and h["cmd_split_r"].max() <= cfg["split_max"]
    assert np.all(h["cmd_krot_r"] == fm.trim().k_op) and np.all(h["cmd_psi0_r"] == 0.0)


def test_relative_airflow_flies_too():
    f = fly("mim", "hover", params=fm.Params(airflow="relative"), duration=2.0)
    assert not f.lost_control and f.summary["max_error"] < 2e-2


def test_tight_limits_make_lost_control_data_not_a_crash():
    gains = default_flight_config()
    gains["limits"]["box_max"][0] = 0.5
    f = fly("scfm", "forward", gains=gains)
    r = f.report()
    assert r["lost_control"] and "flight box" in r["lost_control_reason"]
    assert all(math.isfinite(r[k]) for k in ("energy_J", "rms_error_m", "max_error_m", "final_speed_mps"))


def test_fly_cli_json_csv_and_plot(tmp_path):
    out = cli("fly", "--controller", "mim", "--maneuver", "line", "--json", "--csv", str(tmp_path / "l.csv"), "--plot", str(tmp_path / "l.png"))
    r = json.loads(out.stdout)
    for key in ("energy_J", "mean_power_W", "duration_s", "rms_error_m", "max_error_m", "final_speed_mps", "lost_control"):
        assert key in r
    assert r["lost_control"] is False and r["energy_J"] > 0 and r["duration_s"] == pytest.approx(7.0)
    with (tmp_path / "l.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == [c[0] for c in CSV_COLUMNS]
    assert len(rows) == 175  # 7 s at 25 cycles per second
    assert float(rows[-1]["energy_J"]) < r["energy_J"]
    assert (tmp_path / "l.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("suffix, text", [
    (".toml", "[[waypoint]]\nt = 1.5\nx = 0.3\nz = 0.4\n[[waypoint]]\nt = 3\nx = 0\nz = 0.2\n"),
    (".csv", "t,x,z\n1.5,0.3,0.4\n3,0,0.2\n"),
])
def test_waypoint_files(tmp_path, suffix, text):
    path = tmp_path / f"hop{suffix}"
    path.write_text(text)
    r = json.loads(cli("fly", "--controller", "scfm", "--maneuver", str(path), "--json").stdout)
    assert r["maneuver"] == "hop" and r["duration_s"] == pytest.approx(4.0, abs=0.05)
    assert not r["lost_control"] and r["max_error_m"] < 0.1


@pytest.mark.parametrize("args, needle", [
    (["--controller", "pid", "--maneuver", "hover"], "invalid choice: 'pid'"),
    (["--controller", "mim", "--maneuver", "loop"], 'maneuver "loop" is not one of'),
    (["--controller", "mim", "--maneuver", "hover", "--duration", "-1"], "--duration: duration = -1.0 s is outside"),
    (["--controller", "mim", "--maneuver", "nowhere.csv"], "cannot read"),
])
def test_fly_bad_input_is_one_line_and_exit_2(args, needle):
    r = cli("fly", *args, check=False)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr


def test_bench_writes_tables_and_plots_without_nan(tmp_path):
    rows = run_bench(tmp_path, maneuvers=("hover", "line"), progress=False)
    assert len(rows) == 4
    text = (tmp_path / "energy_per_maneuver.csv").read_text()
    assert "nan" not in text.lower()
    md = (tmp_path / "energy_per_maneuver.md").read_text()
    assert md == markdown_table(rows) and "| line | MIM |" in md
    for m in ("hover", "line"):
        for c in ("mim", "scfm"):
            assert (tmp_path / "plots" / f"{m}_{c}.png").exists()
    assert (tmp_path / "energy_per_maneuver.png").exists()


def test_the_committed_gains_are_what_the_design_script_writes():
    pytest.importorskip("control")
    script = Path(__file__).resolve().parents[1] / "training" / "design_gains.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_readme_tables_are_the_generated_ones():
    script = Path(__file__).resolve().parents[1] / "training" / "update_readme.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_committed_benchmark_table_is_what_the_code_computes():
    from flapmav_env.bench import fly_all, table_rows

    committed = Path(__file__).resolve().parents[1] / "training" / "results" / "baselines" / "energy_per_maneuver.md"
    assert markdown_table(table_rows(fly_all(progress=False))) == committed.read_text()
