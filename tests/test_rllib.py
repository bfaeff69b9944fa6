"""flapmav_env.rllib: the env-runner creator and its seeds (no Ray needed: RLlib's
EnvContext is a dict with a worker_index attribute, stood in for here)."""

import numpy as np
import pytest

from flapmav_env import FlapMavVectorEnv
from flapmav_env.rllib import RunnerVectorEnv, make_runner_env, runner_seeds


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
