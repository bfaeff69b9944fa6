"""The PPO profile of the throughput benchmark (flapmav_env.benchmark.ppo_profile)."""

import pytest

pytest.importorskip("stable_baselines3")

from flapmav_env.benchmark.ppo_profile import PPO_COLUMNS, markdown, profile  # noqa: E402
from flapmav_env.learn.config import TRAIN_DEFAULTS  # noqa: E402


def test_profile_times_ppo_and_its_environment_and_keeps_the_rollout_size():
    cfg = {
        **TRAIN_DEFAULTS,
        "env_id": "FlapMAV-Hover-v4",
        "num_envs": 2,
        "env": {"duration_s": 0.2},
        "ppo": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
    }
    rows = [profile(cfg, 2, rollouts=1), profile(cfg, 4, rollouts=1)]
    for r in rows:
        assert tuple(r) == PPO_COLUMNS
        assert r["steps"] == 32 and r["n_steps"] * r["num_envs"] == 32, r
        assert 0.0 < r["env_s"] < r["wall_s"] and 0.0 < r["env_share"] < 1.0
    md = markdown(rows, 0.15)
    assert "| FlapMAV-Hover-v4 | 4 | 32 | 32 |" in md and "≤ 15% of PPO's wall time" in md
