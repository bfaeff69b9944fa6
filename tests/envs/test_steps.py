"""The step protocol (flapmav_env.envs.steps): the buffers a step writes and the info views over them."""

import numpy as np
import pytest

import flapmav_env as fm
from flapmav_env.envs import INFO_FIELDS, STEP_FIELDS, step_infos


def test_info_keys_and_types_come_from_the_core_table():
    env = fm.FlapMavEnv("Hover", duration_s=0.08)
    env.reset(seed=0)
    _, _, _, tr, info = env.step(np.zeros(5, np.float32))
    assert not tr and list(info) == [f["name"] for f in fm._core.INFO_FIELDS if not f["episode"]]
    _, _, _, tr, info = env.step(np.zeros(5, np.float32))
    assert tr and list(info) == [f["name"] for f in fm._core.INFO_FIELDS]
    assert type(info["lost_control"]) is bool and type(info["episode_steps"]) is int


def test_a_step_info_reads_its_row_lazily_and_acts_as_a_dict():
    table = np.arange(2 * len(INFO_FIELDS), dtype=float).reshape(2, -1)
    table[:, INFO_FIELDS.index("lost_control")] = [0.0, 1.0]
    infos = step_infos(table, np.array([False, True]))
    table[:] = -1.0  # a snapshot: the next step does not change the infos
    step, ended = infos
    assert list(step) == list(STEP_FIELDS) and list(ended) == list(INFO_FIELDS)
    assert step["time_s"] == float(INFO_FIELDS.index("time_s")) and type(step["time_s"]) is float
    assert step["lost_control"] is False and ended["lost_control"] is True
    assert type(ended["episode_steps"]) is int and "episode_steps" not in step
    assert step.get("episode") is None and step.get("episode", 3) == 3
    with pytest.raises(KeyError):
        step["episode_energy_J"]
    copy = step.copy()
    assert type(copy) is dict and copy == dict(step) == step
    step["terminal_observation"] = "x"  # writable, as SB3's wrappers need
    assert step["terminal_observation"] == "x" and len(step) == len(STEP_FIELDS) + 1
    del step["time_s"]
    assert "time_s" not in step and "time_s" in copy


def test_every_vector_env_steps_into_its_buffers_and_returns_them():
    from flapmav_env.envs import FlapMavVectorEnv, StepBuffers

    env = FlapMavVectorEnv("Hover", 3, duration_s=0.08)
    b = env.buffers
    assert isinstance(b, StepBuffers)
    assert (b.obs.shape, b.obs.dtype, b.final_obs.shape, b.info.shape) == (
        (3, env.obs_dim),
        np.float32,
        (3, env.obs_dim),
        (3, len(INFO_FIELDS)),
    )
    assert (b.reward.dtype, b.terminated.dtype, b.truncated.dtype) == (np.float64, np.bool_, np.bool_)
    obs, _ = env.reset(seed=5)
    assert np.array_equal(obs, b.obs)
    stepped = env.step_arrays(np.zeros((3, 5), np.float32))
    assert stepped is b  # the same arrays, overwritten by each step
    reference = FlapMavVectorEnv("Hover", 3, duration_s=0.08)
    reference.reset(seed=5)
    o, r, te, tr, info = reference.step(np.zeros((3, 5), np.float32))
    assert (
        np.array_equal(o, b.obs)
        and np.array_equal(r, b.reward)
        and np.array_equal(te, b.terminated)
        and np.array_equal(tr, b.truncated)
    )
    assert np.array_equal(info["energy_J"], b.column("energy_J")) and b.column("lost_control").dtype == np.bool_
    assert b.step_info(0) == {k: info[k][0].item() for k in STEP_FIELDS}
    assert not b.ended().any()


def test_the_first_step_of_a_sequence_is_the_reset_observation_and_nothing_else():
    from flapmav_env.envs import StepBuffers

    b = StepBuffers.zeros(2, 4)
    b.obs[:] = 1.5
    b.reward[:], b.terminated[:], b.info[:] = 3.0, True, 7.0
    b.start()
    assert np.array_equal(b.final_obs, b.obs) and not b.reward.any() and not b.ended().any() and not b.info.any()
