"""The stable-baselines3 adapter (flapmav_env.envs.sb3.FlapMavVecEnv): the Rust batch as an SB3 VecEnv.

These need the ``train`` extra (torch, stable-baselines3); `make test` installs it."""

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

import flapmav_env as fm  # noqa: E402
from flapmav_env.envs.sb3 import FlapMavVecEnv  # noqa: E402


def test_terminal_observation_and_time_limit_as_sb3_expects():
    env = FlapMavVecEnv("FlapMAV-Hover-v4", 3, duration_s=0.2)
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
            assert {
                k: v for k, v in infos[i].items() if k not in ("terminal_observation", "TimeLimit.truncated")
            } == ref[i][4]
    assert dones.all()
    for i in range(3):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], ref[i][0])
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["episode_energy_J"] == ref[i][4]["episode_energy_J"]
        assert rew[i] == pytest.approx(ref[i][1], rel=1e-6)
    # A lost-control ending is not a time limit.
    crash = FlapMavVecEnv("FlapMAV-Hover-v4", 1, max_error_m=0.02)
    crash.reset()
    for _ in range(100):
        _, _, d, infos = crash.step(np.ones((1, 5), dtype=np.float32))
        if d[0]:
            break
    assert d[0] and infos[0]["TimeLimit.truncated"] is False and infos[0]["lost_control"] is True


def test_works_under_vecmonitor_and_vecnormalize():
    env = VecNormalize(VecMonitor(FlapMavVecEnv("FlapMAV-Hover-v4", 2, duration_s=0.2)))
    obs = env.reset()
    assert obs.shape == (2, fm._core.OBS_DIM) and np.isfinite(obs).all()
    for _ in range(5):
        obs, rew, dones, infos = env.step(np.zeros((2, 5), dtype=np.float32))
    assert dones.all() and np.isfinite(obs).all() and np.isfinite(rew).all()
    assert infos[0]["episode"]["l"] == 5  # VecMonitor saw the episode end


def test_only_flapmav_environments_are_accepted():
    with pytest.raises(ValueError, match="is not a flapmav environment"):
        FlapMavVecEnv("CartPole-v1", 1)


def test_make_vec_env_works_in_process_and_in_subprocesses():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    dummy = make_vec_env("FlapMAV-Hover-v4", n_envs=4, vec_env_cls=DummyVecEnv, seed=0)
    # A subprocess imports nothing of the parent's: the module id imports the package there.
    subproc = make_vec_env("flapmav_env:FlapMAV-Hover-v4", n_envs=4, vec_env_cls=SubprocVecEnv, seed=0)
    try:
        np.testing.assert_array_equal(dummy.reset(), subproc.reset())
        a = np.zeros((4, 5), np.float32)
        np.testing.assert_array_equal(dummy.step(a)[0], subproc.step(a)[0])
    finally:
        subproc.close()
        dummy.close()


def test_per_index_calls_act_on_those_sub_environments_alone():
    env = FlapMavVecEnv("FlapMAV-Hover-v4", 3)
    env.seed(1)
    first = env.reset()
    for _ in range(3):
        moved, *_ = env.step(np.full((3, 5), 0.1, np.float32))
    obs, _ = env.env_method("reset", indices=[1], seed=2)[0]
    after, *_ = env.step(np.zeros((3, 5), np.float32))
    single = fm.FlapMavEnv("Hover")
    np.testing.assert_array_equal(obs, single.reset(seed=2)[0])
    np.testing.assert_array_equal(after[1], single.step(np.zeros(5, np.float32))[0])
    assert not np.array_equal(after[0], first[0])  # the others kept their episodes
    action = env.env_method("baseline_action", "mim", after[2], indices=2)[0]
    np.testing.assert_array_equal(action, env.baseline_actions("mim", after)[2])
    for i in range(3):  # SB3's own custom-call pattern
        env.set_attr("current_step", i, indices=i)
    assert env.get_attr("current_step") == [0, 1, 2]
    env.set_attr("current_step", 12, indices=[0, 2])
    assert env.get_attr("current_step", indices=[0, 2]) == [12, 12]
    with pytest.raises(ValueError, match="shared by all 3 sub-environments"):
        env.set_attr("threads", 1, indices=0)
    with pytest.raises(AttributeError, match="not a method of one sub-environment"):
        env.env_method("step", np.zeros(5))
    assert env.spec.id == "FlapMAV-Hover-v4"


def test_vec_video_recorder_records_the_tiled_frames(tmp_path):
    pytest.importorskip("moviepy")
    from stable_baselines3.common.vec_env import VecVideoRecorder

    env = VecVideoRecorder(
        FlapMavVecEnv("FlapMAV-Hover-v4", 2, render_mode="rgb_array"),
        str(tmp_path / "videos"),
        record_video_trigger=lambda step: step == 0,
        video_length=5,
    )
    env.reset()
    for _ in range(6):
        env.step(np.zeros((2, 5), np.float32))
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
