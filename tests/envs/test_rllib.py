"""flapmav_env.envs.rllib: the env-runner creator and its seeds (no Ray needed: RLlib's
EnvContext is a dict with a worker_index attribute, stood in for here)."""

import numpy as np
import pytest

from flapmav_env import FlapMavVectorEnv
from flapmav_env.envs.rllib import RunnerVectorEnv, make_runner_env, runner_seeds


class EnvContext(dict):
    """What RLlib passes a creator: the env_config, with the runner's index as an attribute."""

    def __init__(self, values, worker_index):
        super().__init__(values)
        self.worker_index = worker_index


def test_no_two_vehicles_of_a_run_share_a_stream():
    # RLlib seeds runner w with seed + w; every vehicle of every runner must still differ.
    seeds = [s for w in range(16) for s in runner_seeds(7 + w, w, 64)]
    assert len(set(seeds)) == len(seeds) == 16 * 64
    assert runner_seeds(7, 3, 4) == runner_seeds(7, 3, 4), "the same run seeds the same vehicles"
    # The naive scheme shares all streams but one between neighbouring runners.
    naive = [7 + w + i for w in range(2) for i in range(4)]
    assert len(set(naive)) < len(naive)


def test_bad_seed_arguments_are_named():
    with pytest.raises(ValueError, match="worker_index = -1"):
        runner_seeds(0, -1, 4)
    with pytest.raises(ValueError, match="num_envs = 0"):
        runner_seeds(0, 0, 0)


def test_a_runner_env_resets_its_vehicles_from_its_own_streams():
    env = make_runner_env(EnvContext({"task": "Square", "num_envs": 3, "w_energy": 8.0}, worker_index=2))
    assert isinstance(env, RunnerVectorEnv) and env.num_envs == 3 and env.worker_index == 2
    assert env.autoreset_mode.name == "NEXT_STEP", "RLlib's sampler assumes NEXT_STEP"
    obs, _ = env.reset(seed=12)
    plain = FlapMavVectorEnv("Square", 3, w_energy=8.0)
    expected, _ = plain.reset(seed=runner_seeds(12, 2, 3))
    np.testing.assert_array_equal(obs, expected)
    other = make_runner_env(EnvContext({"task": "Square", "num_envs": 3, "w_energy": 8.0}, worker_index=3))
    assert not np.array_equal(other.reset(seed=12)[0], obs)
    # A list of seeds is used as given, as by any vector env.
    np.testing.assert_array_equal(env.reset(seed=[1, 2, 3])[0], plain.reset(seed=[1, 2, 3])[0])


def test_the_creator_takes_a_plain_dict_too():
    env = make_runner_env({"num_envs": 2, "worker_index": 1})
    assert env.num_envs == 2 and env.worker_index == 1 and env.single_observation_space.shape == (35,)
    with pytest.raises(ValueError, match="unknown environment argument"):
        make_runner_env({"num_envs": 2, "w_energi": 1.0})


def test_scaled_rewards_follow_sb3s_vecnormalize():
    # The same vehicles, seeds and actions through SB3's VecNormalize (rewards only) and
    # through ScaledReward: the same scaled rewards, and the raw ones kept in info.
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecNormalize

    from flapmav_env.envs.rllib import ScaledReward
    from flapmav_env.envs.sb3 import FlapMavVecEnv

    assert sb3
    seeds = [11, 12, 13]
    ours = ScaledReward(FlapMavVectorEnv("Hover", 3), gamma=0.9, clip=2.0)
    plain = FlapMavVectorEnv("Hover", 3)
    theirs = VecNormalize(
        FlapMavVecEnv("FlapMAV-Hover-v4", 3), norm_obs=False, norm_reward=True, gamma=0.9, clip_reward=2.0
    )
    theirs.seed(seeds[0])  # sub-environment i gets seeds[0] + i
    ours.reset(seed=seeds)
    plain.reset(seed=seeds)
    theirs.reset()
    rng = np.random.default_rng(0)
    steps = 0
    while True:  # until the first episode ends (then NEXT_STEP and SB3's autoreset part ways)
        a = rng.uniform(-0.3, 0.3, (3, 5)).astype(np.float32)
        _, r, term, trunc, info = ours.step(a)
        _, raw, *_ = plain.step(a)
        _, expected, *_ = theirs.step(a)
        np.testing.assert_allclose(r, expected, rtol=1e-5, atol=1e-7)
        np.testing.assert_array_equal(info["raw_reward"], raw)
        steps += 1
        if (term | trunc).any():
            break
    assert steps >= 10 and np.abs(r).max() <= 2.0 and not np.allclose(r, raw)
    with pytest.raises(ValueError, match="gamma = 1.5"):
        ScaledReward(FlapMavVectorEnv("Hover", 1), gamma=1.5)


def test_the_creator_scales_rewards_when_asked():
    from flapmav_env.envs.rllib import ScaledReward

    env = make_runner_env({"num_envs": 2, "scale_reward": {"gamma": 0.99, "clip": 10.0}})
    assert isinstance(env, ScaledReward) and env.single_action_space.shape == (5,)
    assert env.metadata["autoreset_mode"].name == "NEXT_STEP"


def test_the_raw_return_of_a_whole_episode_is_logged_at_its_end():
    # RLlib hands on_episode_end only the episode's last chunk: the whole raw return must be
    # in the last step's info.
    from flapmav_env.envs.rllib import ScaledReward, log_raw_return

    env = ScaledReward(FlapMavVectorEnv("Hover", 2, duration_s=0.2), gamma=0.99)
    plain = FlapMavVectorEnv("Hover", 2, duration_s=0.2)
    env.reset(seed=[3, 4])
    plain.reset(seed=[3, 4])
    total, infos = np.zeros(2), []
    while True:
        a = np.zeros((2, 5), dtype=np.float32)
        _, _, term, trunc, info = env.step(a)
        total += plain.step(a)[1]
        infos.append({k: v[0] for k, v in info.items() if not k.startswith("_") and info["_" + k][0]})
        if term[0] or trunc[0]:
            break
    assert infos[-1]["episode_raw_return"] == pytest.approx(total[0], rel=1e-12)
    assert all("episode_raw_return" not in i for i in infos[:-1])

    class Episode:  # the last chunk only, as RLlib gives it
        def get_infos(self):
            return infos[-3:]

    class Logger:
        def log_value(self, key, value, **kwargs):
            self.logged = (key, value)

    logger = Logger()
    log_raw_return(episode=Episode(), metrics_logger=logger)
    assert logger.logged == ("episode_return_raw", pytest.approx(total[0], rel=1e-12))
