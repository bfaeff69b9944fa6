"""The stable-baselines3 adapter (flapmav_env.sb3.FlapMavVecEnv): the Rust batch as an SB3 VecEnv.

These need the ``train`` extra (torch, stable-baselines3); `make test` installs it."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

import flapmav_env as fm  # noqa: E402
from flapmav_env.sb3 import FlapMavVecEnv  # noqa: E402


def test_terminal_observation_and_time_limit_as_sb3_expects():
    env = FlapMavVecEnv("FlapMAV-Hover-v2", 3, duration_s=0.2)
    single = [fm.FlapMavEnv("Hover", duration_s=0.2) for _ in range(3)]
    env.seed(9)
    obs = env.reset()
    for i, s in enumerate(single):
        np.testing.assert_array_equal(obs[i], s.reset(seed=9 + i)[0])
    a = np.zeros((3, 5), dtype=np.float32)
    for _ in range(5):
        obs, rew, dones, infos = env.step(a)
        ref = [s.step(a[i]) for i, s in enumerate(single)]
        for i in range(3):  # every step's info, not only the last
            assert {k: v for k, v in infos[i].items() if k not in ("terminal_observation", "TimeLimit.truncated")} == ref[i][4]
    assert dones.all()
    for i in range(3):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], ref[i][0])
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["episode_energy_J"] == ref[i][4]["episode_energy_J"]
        assert rew[i] == pytest.approx(ref[i][1], rel=1e-6)
    # A lost-control ending is not a time limit.
    crash = FlapMavVecEnv("FlapMAV-Hover-v2", 1, max_error_m=0.02)
    crash.reset()
    for _ in range(100):
        _, _, d, infos = crash.step(np.ones((1, 5), dtype=np.float32))
        if d[0]:
            break
    assert d[0] and infos[0]["TimeLimit.truncated"] is False and infos[0]["lost_control"] is True


def test_works_under_vecmonitor_and_vecnormalize():
    env = VecNormalize(VecMonitor(FlapMavVecEnv("FlapMAV-Hover-v2", 2, duration_s=0.2)))
    obs = env.reset()
    assert obs.shape == (2, fm._core.OBS_DIM) and np.isfinite(obs).all()
    for _ in range(5):
        obs, rew, dones, infos = env.step(np.zeros((2, 5), dtype=np.float32))
    assert dones.all() and np.isfinite(obs).all() and np.isfinite(rew).all()
    assert infos[0]["episode"]["l"] == 5  # VecMonitor saw the episode end


def test_only_flapmav_environments_are_accepted():
    with pytest.raises(ValueError, match="is not a flapmav environment"):
        FlapMavVecEnv("CartPole-v1", 1)
