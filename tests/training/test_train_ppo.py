"""training/train_ppo.py: a short PPO run, checkpoints and resuming.

These need the ``train`` extra (torch, stable-baselines3); `make test` installs it."""

import csv
import json
import math

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from flapmav_env.envs.sb3 import FlapMavVecEnv  # noqa: E402


def test_ppo_smoke_trains_finitely_and_checkpoints_round_trip(tmp_path, run_train):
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
    # A checkpoint and its normalisation load back, without unpickling, and act exactly as
    # SB3's own (unpickling) loader and VecNormalize make them act.
    from stable_baselines3 import PPO

    from flapmav_env.study.checkpoints import load_ppo, normalizer

    ckpt = tmp_path / "checkpoints" / "model_2048_steps.zip"
    stats = tmp_path / "checkpoints" / "model_vecnormalize_2048_steps.json"
    assert ckpt.exists() and stats.exists() and not list(tmp_path.rglob("*.pkl"))
    venv = normalizer(stats, FlapMavVecEnv("FlapMAV-Hover-v4", 1), training=False)
    model = load_ppo(ckpt, observation_space=venv.observation_space, action_space=venv.action_space)
    assert model.num_timesteps == 2048
    obs = venv.reset()
    a = model.predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a, PPO.load(str(ckpt)).predict(obs, deterministic=True)[0])
    final = load_ppo(tmp_path / "model.zip", observation_space=venv.observation_space, action_space=venv.action_space)
    assert np.isfinite(a).all() and np.isfinite(final.predict(obs)[0]).all()


def test_resume_continues_the_step_count(tmp_path, run_train):
    run_train(tmp_path, 1024)
    r = run_train(tmp_path, 2048, "--resume")
    assert "resuming from" in r.stdout and "at 1024 steps" in r.stdout
    assert json.loads((tmp_path / "train_meta.json").read_text())["timesteps"] == 2048
    with (tmp_path / "progress.csv").open() as fh:
        steps = [int(float(row["time/total_timesteps"])) for row in csv.DictReader(fh)]
    # The log keeps the first run's rows: the learning curve starts at the start.
    assert steps == sorted(steps) and steps[0] <= 512 and steps[-1] == 2048
