"""``flapmav forces`` and ``flapmav trim`` (flapmav_env.cli.model), run as a user runs them."""

import json

import pytest

import flapmav_env as fm

W = fm.Params().weight_N


def test_forces_json_gives_the_thesis_lift_and_no_thrust(cli):
    out = json.loads(cli("forces", "--krot", "1.5e-3", "--psi0-deg", "0", "--json").stdout)
    for key in ("lift_N", "thrust_N", "lateral_N", "stroke_power_W", "pitch_min_deg", "pitch_max_deg"):
        assert isinstance(out[key], float)
    assert out["lift_N"] / W == pytest.approx(0.7252, rel=0.03)
    assert abs(out["thrust_N"]) < 1e-9 * W
    assert out["lateral_N"] > 0, "outward positive"


def test_forces_defaults_to_hover_at_k_op(cli):
    out = json.loads(cli("forces", "--json").stdout)
    assert out["krot"] == pytest.approx(fm.trim().k_op, rel=1e-12)
    assert out["lift_bw"] == pytest.approx(0.5, abs=1e-9)


def test_forces_flags_reach_the_model(cli):
    out = json.loads(cli("forces", "--krot", "4e-3", "--psi0-deg", "-10", "--split", "0.45", "--json").stdout)
    direct = fm.stroke_average(4e-3, -0.17453292519943295, split=0.45)
    assert out["thrust_N"] == pytest.approx(direct.thrust_N, rel=1e-12)
    slow = json.loads(cli("forces", "--krot", "4e-3", "--frequency-hz", "20", "--json").stdout)
    assert slow["lift_N"] < json.loads(cli("forces", "--krot", "4e-3", "--json").stdout)["lift_N"]


def test_trim_json(cli):
    out = json.loads(cli("trim", "--json").stdout)
    assert out["k_op"] == pytest.approx(fm.trim().k_op, rel=1e-12)
    assert out["lift_N"] == pytest.approx(W / 2, rel=1e-9)


def test_config_file_reaches_the_model(tmp_path, cli):
    cfg = tmp_path / "heavy.toml"
    cfg.write_text("m_body = 4.4e-3\n")
    out = json.loads(cli("trim", "--json", "--config", str(cfg)).stdout)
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
def test_bad_input_is_one_line_on_stderr_and_exit_2(args, needle, cli):
    r = cli("forces", *args, check=False)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_unknown_config_key_is_one_line(tmp_path, cli):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("rhoo = 1.0\n")
    r = cli("trim", "--config", str(cfg), check=False)
    assert r.returncode == 2 and "unknown field `rhoo`" in r.stderr and len(r.stderr.strip().splitlines()) == 1
