"""training/kill_resume.py: SB3 and RLlib trainings killed with SIGKILL after a checkpoint
resume to their totals, losing at most the steps since that checkpoint; a damaged
checkpoint stops the resume with an error that names the file."""

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "training"))
import kill_resume  # noqa: E402


@pytest.mark.parametrize("trainer", ["sb3", "rllib"])
def test_a_killed_run_resumes_to_its_total_losing_at_most_an_interval(tmp_path, trainer):
    pytest.importorskip("stable_baselines3")
    if trainer == "rllib":
        pytest.importorskip("ray")
    r = kill_resume.kill_and_resume(trainer, tmp_path / trainer, timesteps=4096, every=1024, timeout_s=300)
    assert r.reached_total and r.final_timesteps >= 4096
    # Killed half an interval past the first checkpoint, it resumed from that checkpoint.
    assert r.logged_at_kill >= r.resumed_from + 512 and r.resumed_from >= 1024
    assert 0 < r.lost_steps <= 1024 and r.within_interval
    assert "| " + trainer + " | 4096 | 1024 |" in kill_resume.markdown([r])


def test_a_truncated_checkpoint_stops_the_resume_naming_it(tmp_path, run_train):
    pytest.importorskip("stable_baselines3")
    run_train(tmp_path, 1024)
    ckpt = tmp_path / "checkpoints" / "model_1024_steps.zip"
    ckpt.write_bytes(ckpt.read_bytes()[:1000])
    cmd = [
        sys.executable,
        str(ROOT / "training" / "train_ppo.py"),
        "--config",
        str(ROOT / "training" / "configs" / "hover.toml"),
        "--out",
        str(tmp_path),
        "--timesteps",
        "2048",
        "--num-envs",
        "4",
        "--quiet",
        "--resume",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and f"cannot resume: {ckpt}: not a readable SB3 model zip" in r.stderr


def test_statistics_for_another_environment_stop_the_resume_naming_them(tmp_path, run_train):
    pytest.importorskip("stable_baselines3")
    run_train(tmp_path, 1024)
    stats = tmp_path / "checkpoints" / "model_vecnormalize_1024_steps.json"
    doc = json.loads(stats.read_text())  # as if saved for an environment with one observation more
    doc["obs"] = {"mean": doc["obs"]["mean"] + [0.0], "var": doc["obs"]["var"] + [1.0], "count": doc["obs"]["count"]}
    stats.write_text(json.dumps(doc))
    cmd = [
        sys.executable,
        str(ROOT / "training" / "train_ppo.py"),
        "--config",
        str(ROOT / "training" / "configs" / "hover.toml"),
        "--out",
        str(tmp_path),
        "--timesteps",
        "2048",
        "--num-envs",
        "4",
        "--quiet",
        "--resume",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and f"cannot resume: {stats}: statistics of observations of shape" in r.stderr


def test_bad_arguments_are_named(tmp_path):
    with pytest.raises(SystemExit):
        kill_resume.main(["--out", str(tmp_path), "--trainers", "sb3,keras"])
