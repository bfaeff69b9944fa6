"""The baselines as policies (flapmav_env.envs.policies.BaselinePolicy), acting through the environments."""

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.envs import FlapMavVectorEnv
from flapmav_env.envs.policies import BaselinePolicy


@pytest.mark.parametrize("controller, actuation", [("mim", "impedance"), ("scfm", "scfm")])
def test_baselines_fly_the_square_through_the_env(controller, actuation):
    env = FlapMavVectorEnv("Square", 3, actuation=actuation)
    policy = BaselinePolicy(controller, env)
    obs, _ = env.reset(seed=0)
    worst, ended = 0.0, np.zeros(3, dtype=bool)
    for _ in range(300):  # 10 s; SCFM cycles vary in length
        obs, r, te, tr, info = env.step(policy.predict(obs)[0])
        assert not te.any()
        worst = max(worst, info.get("tracking_error_m", np.zeros(3)).max())
        ended |= tr
        if ended.all():
            break
    assert ended.all() and worst < 0.05


def test_a_single_env_gets_one_action_and_a_batch_one_per_vehicle():
    single = fm.FlapMavEnv("Hover")
    obs, _ = single.reset(seed=0)
    action, state = BaselinePolicy("mim", single).predict(obs)
    assert action.shape == (5,) and state is None
    vec = FlapMavVectorEnv("Hover", 2, actuation="scfm")
    obs, _ = vec.reset(seed=0)
    assert BaselinePolicy("scfm", vec).predict(obs)[0].shape == (2, 4)


def test_an_unknown_controller_is_refused_by_name():
    with pytest.raises(ValueError, match="controller = 'pid' is not one of mim, scfm"):
        BaselinePolicy("pid", fm.FlapMavEnv("Hover"))
