"""stable-baselines3: the VecEnv adapter, a short PPO run, checkpoints and resuming.

These need the ``train`` extra (torch, stable-baselines3); `make test` installs it."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

import flapmav_env as fm  # noqa: E402
from flapmav_env.sb3 import FlapMavVecEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_terminal_observation_and_time_limit_as_sb3_expects():
    env = FlapMavVecEnv("FlapMAV-Hover-v0", 3, duration=0.2)
    single = [fm.FlapMavEnv("Hover", duration=0.2) for _ in range(3)]
    env.seed(9)
    obs = env.reset()
    for i, s in enumerate(single):
        np.testing.assert_array_equal(obs[i], s.reset(seed=9 + i)[0])
    a = np.zeros((3, 5), dtype=np.float32)
    for _ in range(5):
        obs, rew, dones, infos = env.step(a)
        ref = [s.step(a[i]) for i, s in enumerate(single)]
    assert dones.all()
    for i in range(3):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], ref[i][0])
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["episode_energy_J"] == ref[i][4]["episode_energy_J"]
        assert rew[i] == pytest.approx(ref[i][1], rel=1e-6)
    # A lost-control ending is not a time limit.
    crash = FlapMavVecEnv("FlapMAV-Hover-v0", 1, max_error_m=0.02)
    crash.reset()
    for _ in range(100):
        _, _, d, infos = crash.step(np.ones((1, 5), dtype=np.float32))
        if d[0]:
            break
    assert d[0] and infos[0]["TimeLimit.truncated"] is False and infos[0]["lost_control"] is True


def test_works_under_vecmonitor_and_vecnormalize():
    env = VecNormalize(VecMonitor(FlapMavVecEnv("FlapMAV-Hover-v0", 2, duration=0.2)))
    obs = env.reset()
    assert obs.shape == (2, 29) and np.isfinite(obs).all()
    for _ in range(5):
        obs, rew, dones, infos = env.step(np.zeros((2, 5), dtype=np.float32))
    assert dones.all() and np.isfinite(obs).all() and np.isfinite(rew).all()
    assert infos[0]["episode"]["l"] == 5  # VecMonitor saw the episode end


def run_train(out, timesteps, *extra):
    cmd = [
        sys.executable, str(ROOT / "training" / "train_ppo.py"),
        "--config", str(ROOT / "training" / "configs" / "hover.toml"),
        "--out", str(out), "--timesteps", str(timesteps), "--num-envs", "4", "--seed", "3", "--quiet",
        "--set", "ppo.n_steps=128", "--set", "ppo.batch_size=256", "--set", "ppo.n_epochs=2",
        "--set", "checkpoint_every=1024", *extra,
    ]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def test_ppo_smoke_trains_finitely_and_checkpoints_round_trip(tmp_path):
    run_train(tmp_path, 2048)
    with (tmp_path / "progress.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4  # 2048 steps / (4 envs x 128)
    for key in ("train/loss", "train/value_loss", "train/policy_gradient_loss", "rollout/ep_rew_mean"):
        values = [float(r[key]) for r in rows if r.get(key)]
        assert values and all(math.isfinite(v) for v in values), key
    meta = json.loads((tmp_path / "train_meta.json").read_text())
    assert meta["timesteps"] == 2048 and meta["seed"] == 3 and "cores" in meta["hardware"]
    assert list((tmp_path).glob("events.out.tfevents.*"))
    # A checkpoint and its normalisation load back and act exactly as saved.
    from stable_baselines3 import PPO

    ckpt = tmp_path / "checkpoints" / "model_2048_steps.zip"
    stats = tmp_path / "checkpoints" / "model_vecnormalize_2048_steps.pkl"
    assert ckpt.exists() and stats.exists()
    model = PPO.load(str(ckpt))
    assert model.num_timesteps == 2048
    model.save(str(tmp_path / "again.zip"))
    again = PPO.load(str(tmp_path / "again.zip"))
    venv = VecNormalize.load(str(stats), FlapMavVecEnv("FlapMAV-Hover-v0", 1))
    venv.training = False
    obs = venv.reset()
    a = model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, again.predict(obs, deterministic=True)[0])
    assert np.isfinite(a).all() and np.isfinite(PPO.load(str(tmp_path / "model.zip")).predict(obs)[0]).all()


def test_resume_continues_the_step_count(tmp_path):
    run_train(tmp_path, 1024)
    r = run_train(tmp_path, 2048, "--resume")
    assert "resuming from" in r.stdout and "at 1024 steps" in r.stdout
    assert json.loads((tmp_path / "train_meta.json").read_text())["timesteps"] == 2048
    with (tmp_path / "progress.csv").open() as fh:
        steps = [int(float(row["time/total_timesteps"])) for row in csv.DictReader(fh)]
    assert steps[-1] == 2048


def test_evaluate_scores_a_saved_policy_and_the_baselines(tmp_path):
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
    assert len(rows) == 18 and all(row["seeds"] == "2" for row in rows)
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
