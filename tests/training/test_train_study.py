"""training/train_study.py: the published study's runs, in parallel, resumable, recorded.
Needs the ``train`` extra."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))
import train_study  # noqa: E402


def study(tmp_path, *extra):
    cmd = [sys.executable, str(ROOT / "training" / "train_study.py"), "--out", str(tmp_path / "pol"),
           "--runs", str(tmp_path / "runs"), "--seeds", "0", "--timesteps", "1", "--groups", "mim_w0.5", "scfm_w2", *extra]
    return subprocess.run(cmd, capture_output=True, text=True)


def test_the_study_trains_every_group_once_and_skips_what_is_done(tmp_path):
    r = study(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 of 2 runs to train" in r.stdout
    for group, actuation, w in (("mim_w0.5", "impedance", 0.5), ("scfm_w2", "scfm", 2.0)):
        folder = tmp_path / "pol" / group / "seed0"
        assert all((folder / f).exists() for f in train_study.SAVED)
        env = json.loads((folder / "train_meta.json").read_text())["config"]["env"]
        assert env.get("actuation", "impedance") == actuation and env["w_energy"] == w and env["threads"] == 1
    record = json.loads((tmp_path / "pol" / "study.json").read_text())
    assert record["runs_trained"] == 2 and set(record["groups"]) == {"mim_w0.5", "scfm_w2"}
    again = study(tmp_path)
    assert again.returncode == 0 and "0 of 2 runs to train" in again.stdout
    assert json.loads((tmp_path / "pol" / "study.json").read_text()) == record
    # A command that trains one more group adds it to the record, keeping the others.
    more = study(tmp_path, "--groups", "mim_w2")
    assert more.returncode == 0 and "1 of 1 runs to train" in more.stdout
    record = json.loads((tmp_path / "pol" / "study.json").read_text())
    assert list(record["groups"]) == ["mim_w0.5", "mim_w2", "scfm_w2"] and record["runs_trained"] == 3


def test_the_study_is_four_energy_weights_and_the_scfm_generalist():
    assert [g.name for g in train_study.STUDY] == ["mim_w0.5", "mim_w2", "mim_w8", "mim_w32", "scfm_w2"]
    assert all((ROOT / "training" / "configs" / g.config).exists() for g in train_study.STUDY)


def test_an_unknown_group_or_no_jobs_is_refused_by_name(tmp_path):
    r = study(tmp_path, "--groups", "mim_w3")
    assert r.returncode == 2 and "--groups mim_w3: not in the study" in r.stderr
    r = study(tmp_path, "--jobs", "0")
    assert r.returncode == 2 and "--jobs = 0 must be at least 1" in r.stderr
