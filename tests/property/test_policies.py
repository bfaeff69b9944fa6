"""Property tests of the baseline policies (flapmav_env.envs.policies.BaselinePolicy): any
controller name, any observation, single or vector env: a clean error or finite actions
in [-1, 1]."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from flapmav_env import _core
from flapmav_env.envs import FlapMavEnv, FlapMavVectorEnv
from flapmav_env.envs.policies import BaselinePolicy

from .conftest import counted
from .strategies import NASTY_FLOATS, assert_finite, attempt, wrong_types

ENVS = {"single": FlapMavEnv(), "vector": FlapMavVectorEnv(num_envs=2), "single_scfm": FlapMavEnv(actuation="scfm")}
obs = st.one_of(
    hnp.arrays(
        np.float32,
        st.sampled_from([(_core.OBS_DIM,), (2, _core.OBS_DIM), (1, _core.OBS_DIM), (3,), (0,)]),
        elements=st.one_of(st.floats(-5, 5, width=32), st.sampled_from(NASTY_FLOATS).map(np.float32)),
    ),
    wrong_types,
)


@given(
    controller=st.one_of(st.sampled_from(["mim", "scfm"]), st.text(max_size=4), wrong_types),
    env=st.sampled_from(sorted(ENVS)),
    observation=obs,
)
@example(controller="mim", env="single", observation=np.full(_core.OBS_DIM, np.nan, np.float32))  # NaN actions before
@counted("policies.BaselinePolicy")
def test_predict(controller, env, observation):
    ok, policy = attempt(BaselinePolicy, controller, ENVS[env], names=("controller",))
    if not ok:
        return
    ok, out = attempt(policy.predict, observation, names=("obs", "controller", "actuation", "action"))
    if ok:
        actions, state = out
        assert state is None
        assert_finite(actions)
        assert np.all(np.abs(actions) <= 1.0)
