"""``flapmav replay`` (flapmav_env.cli.replay), run as a user runs it: one flight, two side by
side (a baseline and a saved policy), and the bad inputs, each one line and exit status 2."""

import json
import re
import shutil
from pathlib import Path

import pytest

from flapmav_env.study.evaluation import policy_folders

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "training" / "policies" / "study"


def _runs(path):
    text = path.read_text()
    return json.loads(re.search(r"const DATA = (\{.*?\});\n", text, re.S).group(1).replace("<\\/", "</"))["runs"]


def test_one_flight(tmp_path, cli):
    out = tmp_path / "forward.html"
    r = cli("replay", "--controller", "mim", "--maneuver", "forward", "--duration", "1", "--out", str(out))
    assert re.fullmatch(r"wrote .*forward\.html \(\d\.\d\d MB\): MIM, 1\.00 s\n", r.stdout)
    runs = _runs(out)
    assert [x["label"] for x in runs] == ["MIM"] and len(runs[0]["t"]) == 25


def test_two_baselines_side_by_side_with_every(tmp_path, cli):
    out = tmp_path / "hover.html"
    cli(
        "replay",
        "--controller",
        "mim+roll",
        "--controller",
        "scfm",
        "--task",
        "Hover",
        "--every",
        "5",
        "--out",
        str(out),
    )
    runs = _runs(out)
    assert [x["label"] for x in runs] == ["MIM+ROLL", "SCFM"]
    assert [x["actuation"] for x in runs] == ["impedance", "scfm"]
    assert len(runs[0]["t"]) == 6  # rows 0, 5, ..., 20 and the last


def test_a_policy_beside_a_baseline(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from flapmav_env.cli import main

    out = tmp_path / "policy.html"
    policy = policy_folders(STUDY / "mim_w2")[0]
    # in process: torch is loaded once for the suite, not per command
    assert (
        main(["replay", "--policy", str(policy), "--controller", "mim", "--maneuver", "hover", "--out", str(out)]) == 0
    )
    assert "MIM vs PPO-MIM w2 (seed 0)" in capsys.readouterr().out
    runs = _runs(out)
    assert runs[0]["label"] == "MIM" and runs[1]["label"] == "PPO-MIM w2 (seed 0)"
    assert runs[1]["end_s"] == pytest.approx(1.0) and len(runs[1]["t"]) == 25


def _error(r, pattern):
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and re.match(r"flapmav replay: error: ", r.stderr), r.stderr
    assert re.search(pattern, r.stderr), r.stderr


class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def test_bad_input_is_one_line_naming_it(tmp_path, cli, capsys):
    from flapmav_env.cli import main

    def run(*args):  # in process, as the command runs
        status = main(["replay", *args])
        captured = capsys.readouterr()
        return _Result(status, captured.out, captured.err)

    out = str(tmp_path / "x.html")
    # one as a user runs it, the others in process
    _error(cli("replay", "--controller", "mim", "--maneuver", "loop", "--out", out, check=False), "--maneuver = 'loop'")
    empty = tmp_path / "empty"
    empty.mkdir()
    _error(run("--policy", str(empty), "--task", "Hover", "--out", out), "no policy there")
    meta_only = tmp_path / "meta_only"
    meta_only.mkdir()
    shutil.copy(policy_folders(STUDY / "mim_w2")[0] / "train_meta.json", meta_only)
    _error(run("--policy", str(meta_only), "--task", "Hover", "--out", out), "no model.zip")
    _error(run("--policy", str(tmp_path / "nowhere"), "--task", "Hover", "--out", out), "no such folder")
    _error(run("--out", out), "nothing to replay")
    _error(run("--controller", "mim", "--task", "Hover", "--every", "0", "--out", out), "--every = 0")
    _error(run("--controller", "mim", "--task", "Fly", "--out", out), "--task = 'Fly'")
    _error(run("--controller", "mim", "--task", "RandomWaypoints", "--out", out), "--controller needs --maneuver")
    assert not Path(out).exists()


def test_a_run_too_long_for_the_limit_names_the_every_to_use(tmp_path, cli):
    out = tmp_path / "long.html"
    args = ["replay", "--controller", "mim", "--maneuver", "square", "--duration", "4", "--max-mb", "0.95"]
    r = cli(*args, "--out", str(out), check=False)
    _error(r, r"over the 0\.95 MB limit: keep fewer rows with --every \d+")
    every = re.search(r"--every (\d+)", r.stderr).group(1)
    cli(*args, "--every", every, "--out", str(out))
    assert out.stat().st_size <= 0.95e6
