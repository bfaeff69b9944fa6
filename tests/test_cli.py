"""The `flapmav` command, run as a user runs it."""

import csv
import json
import subprocess
import sys

import pytest

import flapmav_env as fm

W = fm.Params().weight_N


def run(*args, check=True):
    r = subprocess.run([sys.executable, "-m", "flapmav_env", *args], capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def test_forces_json_gives_the_thesis_lift_and_no_thrust():
    out = json.loads(run("forces", "--krot", "1.5e-3", "--psi0-deg", "0", "--json").stdout)
    for key in ("lift_N", "thrust_N", "lateral_N", "stroke_power_W", "pitch_min_deg", "pitch_max_deg"):
        assert isinstance(out[key], float)
    assert out["lift_N"] / W == pytest.approx(0.7252, rel=0.03)
    assert abs(out["thrust_N"]) < 1e-9 * W
    assert out["lateral_N"] > 0, "outward positive"


def test_forces_defaults_to_hover_at_k_op():
    out = json.loads(run("forces", "--json").stdout)
    assert out["krot"] == pytest.approx(fm.trim().k_op, rel=1e-12)
    assert out["lift_bw"] == pytest.approx(0.5, abs=1e-9)


def test_forces_flags_reach_the_model():
    out = json.loads(run("forces", "--krot", "4e-3", "--psi0-deg", "-10", "--split", "0.45", "--json").stdout)
    direct = fm.stroke_average(4e-3, -0.17453292519943295, split=0.45)
    assert out["thrust_N"] == pytest.approx(direct.thrust_N, rel=1e-12)
    slow = json.loads(run("forces", "--krot", "4e-3", "--frequency-hz", "20", "--json").stdout)
    assert slow["lift_N"] < json.loads(run("forces", "--krot", "4e-3", "--json").stdout)["lift_N"]


def test_trim_json():
    out = json.loads(run("trim", "--json").stdout)
    assert out["k_op"] == pytest.approx(fm.trim().k_op, rel=1e-12)
    assert out["lift_N"] == pytest.approx(W / 2, rel=1e-9)


def test_config_file_reaches_the_model(tmp_path):
    cfg = tmp_path / "heavy.toml"
    cfg.write_text("m_body = 4.4e-3\n")
    out = json.loads(run("trim", "--json", "--config", str(cfg)).stdout)
    assert out["k_op"] == pytest.approx(fm.trim(fm.Params(m_body=4.4e-3)).k_op, rel=1e-12)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--krot", "0"], "--krot: krot = 0.0 N*m/rad is outside the allowed range (0, inf)"),
        (["--krot", "nan"], "'nan' is not a finite number"),
        (["--psi0-deg", "90"], "--psi0-deg: psi0 = "),
        (["--split", "1"], "--split: split = 1.0 is outside the allowed range (0, 1)"),
        (["--frequency-hz", "-25"], "--frequency-hz: omega = "),
        (["--amplitude-deg", "inf"], "'inf' is not a finite number"),
        (["--config", "missing.toml"], "cannot read missing.toml"),
    ],
)
def test_bad_input_is_one_line_on_stderr_and_exit_2(args, needle):
    r = run("forces", *args, check=False)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_unknown_config_key_is_one_line(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("rhoo = 1.0\n")
    r = run("trim", "--config", str(cfg), check=False)
    assert r.returncode == 2 and "unknown field `rhoo`" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_sweep_writes_csv_and_plots(tmp_path):
    r = run("sweep", "--out", str(tmp_path), "--n-krot", "7", "--n-psi0", "5", "--quiet")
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


def test_sweep_refuses_a_bad_grid(tmp_path):
    r = run("sweep", "--out", str(tmp_path), "--n-krot", "1", check=False)
    assert r.returncode == 2 and "n_krot = 1 is outside the allowed range [2, 2001]" in r.stderr


def test_python_m_and_console_script_agree():
    import shutil

    exe = shutil.which("flapmav") or str(__import__("pathlib").Path(sys.executable).with_name("flapmav"))
    a = subprocess.run([exe, "trim", "--json"], capture_output=True, text=True, check=True).stdout
    assert a == run("trim", "--json").stdout
