"""``flapmav evaluate`` (flapmav_env.cli.evaluate), run as a user runs it, on a freshly trained
policy and on the published ones.

These need the ``train`` extra (torch, stable-baselines3); `make test` installs it."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

sb3 = pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]


def test_evaluate_scores_a_saved_policy_and_the_baselines(tmp_path, run_train):
    run_train(tmp_path / "policy", 1024)
    r = subprocess.run(
        [sys.executable, "-m", "flapmav_env", "evaluate", "--policy", str(tmp_path / "policy"), "--seeds", "0", "1",
         "--out", str(tmp_path / "eval"), "--quiet"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    with (tmp_path / "eval" / "evaluation.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {row["agent"] for row in rows} == {"PPO (Hover)", "MIM", "SCFM"}
    assert len(rows) == 21 and all(row["seeds"] == "2" for row in rows)
    assert "nan" not in (tmp_path / "eval" / "evaluation.csv").read_text().lower()


def test_the_published_evaluation_is_what_flapmav_evaluate_gives_on_the_committed_policies(tmp_path):
    policies = ROOT / "training" / "policies"
    published = ROOT / "training" / "results" / "evaluation" / "evaluation.md"
    r = subprocess.run(
        [sys.executable, "-m", "flapmav_env", "evaluate", "--policy", str(policies / "hover"),
         "--policy", str(policies / "takeoff_descent"), "--seeds", "0", "1", "2", "3", "4",
         "--out", str(tmp_path), "--quiet"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "evaluation.md").read_text() == published.read_text()
