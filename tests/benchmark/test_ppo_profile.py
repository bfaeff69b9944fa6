"""The PPO profile of the throughput benchmark (flapmav_env.benchmark.ppo_profile)."""

import pytest

pytest.importorskip("stable_baselines3")

from flapmav_env.benchmark.ppo_profile import (  # noqa: E402
    DEFAULTS_COLUMNS,
    PPO_COLUMNS,
    SETTINGS,
    defaults,
    markdown,
    markdown_defaults,
    profile,
)
from flapmav_env.learn.config import TRAIN_DEFAULTS  # noqa: E402

TINY = {
    **TRAIN_DEFAULTS,
    "env_id": "FlapMAV-Hover-v4",
    "num_envs": 2,
    "env": {"duration_s": 0.2},
    "ppo": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
}


def test_profile_times_ppo_and_its_environment_and_keeps_the_rollout_size():
    rows = [profile(TINY, 2, rollouts=1), profile(TINY, 4, rollouts=1)]
    for r in rows:
        assert tuple(r) == PPO_COLUMNS
        assert r["steps"] == 32 and r["n_steps"] * r["num_envs"] == 32, r
        assert 0.0 < r["env_s"] < r["wall_s"] and 0.0 < r["env_share"] < 1.0
    md = markdown(rows, 0.15)
    assert "| FlapMAV-Hover-v4 | 4 | 32 | 32 |" in md and "≤ 15% of PPO's wall time" in md


def test_the_defaults_run_each_thread_setting_in_its_own_process_and_check_the_target():
    # Every default and one thread each (two fresh processes: each imports torch).
    rows = defaults(TINY, rounds=1, rollouts=1, settings=(SETTINGS[0], SETTINGS[-1]))
    assert SETTINGS[0] == (None, None) and SETTINGS[-1] == (1, 1) and len(SETTINGS) == 4
    assert [tuple(r) for r in rows] == [DEFAULTS_COLUMNS] * 2
    assert [(r["torch_threads"], r["env_threads"]) for r in rows] == [("default", "default"), ("1", "1")]
    for r in rows:
        assert r["round"] == 0 and r["steps"] == 32 and r["steps_per_s"] > 0 and 0.0 < r["env_share"] < 1.0, r
    assert rows[1]["torch_threads_used"] == 1
    md = markdown_defaults(rows, 0.95)
    assert "| default | default |" in md and "| 1 | 1 |" in md and "| 100% |" in md
    assert "every default (torch's threads, the environment's threads) ≥ 95% of the best setting's steps/s" in md
    assert md.rstrip().endswith(("| yes |", "| **no** |"))
