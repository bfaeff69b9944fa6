"""``flapmav evaluate`` (flapmav_env.cli.evaluate), run as a user runs it, on a freshly trained
policy and on the published study.

These need the ``train`` extra (torch, stable-baselines3); `make test` installs it."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from tests.published import assert_reproduces, learned

sb3 = pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]


def test_evaluate_scores_a_saved_policy_and_the_baselines(tmp_path, run_train):
    run_train(tmp_path / "policy", 1024)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "flapmav_env",
            "evaluate",
            "--policy",
            str(tmp_path / "policy"),
            "--seeds",
            "0",
            "1",
            "--out",
            str(tmp_path / "eval"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    with (tmp_path / "eval" / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {row["agent"] for row in rows} == {"PPO-MIM w2 (Hover)", "MIM", "MIM+roll", "SCFM"}
    # A Hover specialist is scored on Hover only; the baselines on all seven maneuvers.
    assert [row["maneuver"] for row in rows if row["agent"] == "PPO-MIM w2 (Hover)"] == ["Hover"]
    assert len(rows) == 1 + 7 * 3 and all(row["seeds"] == "2" for row in rows)
    for name in ("runs.csv", "evaluation.csv", "evaluation.md", "pareto.md", "actuation.md", "best.md"):
        assert "nan" not in (tmp_path / "eval" / name).read_text().lower(), name
    assert (tmp_path / "eval" / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_published_evaluation_is_what_flapmav_evaluate_gives_on_the_committed_study(tmp_path):
    published = ROOT / "training" / "results" / "evaluation"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "flapmav_env",
            "evaluate",
            "--policy",
            str(ROOT / "training" / "policies" / "study"),
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    for name in ("evaluation.md", "pareto.md", "actuation.md", "best.md", "evaluation.csv", "runs.csv"):
        assert_reproduces((tmp_path / name).read_text(), published / name, learned)


def test_tasks_narrow_the_evaluation_and_bad_ones_are_named(tmp_path, capsys):
    from flapmav_env.cli import main

    assert main(["evaluate", "--tasks", "Hovr", "--out", str(tmp_path)]) == 2
    assert "--tasks = Hovr is not among the maneuvers Hover, Square" in capsys.readouterr().err
    assert main(["evaluate", "--tasks", "Hover", "Turn", "--seeds", "1", "--out", str(tmp_path), "--quiet"]) == 0
    rows = (tmp_path / "runs.csv").read_text().splitlines()[1:]
    assert sorted({r.split(",")[0] for r in rows}) == ["Hover", "Turn"] and len(rows) == 2 * 3  # the three baselines


def test_the_published_trainer_comparison_is_what_flapmav_evaluate_gives(tmp_path):
    # make trainers: SB3 and RLlib policies of the hover config, scored on Hover.
    pytest.importorskip("ray")
    published = ROOT / "training" / "results" / "trainers"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "flapmav_env",
            "evaluate",
            "--policy",
            str(ROOT / "training" / "policies" / "trainers"),
            "--tasks",
            "Hover",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    for name in ("evaluation.md", "evaluation.csv", "runs.csv"):
        assert_reproduces((tmp_path / name).read_text(), published / name, learned)
