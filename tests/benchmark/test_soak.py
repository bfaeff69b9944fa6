"""flapmav_env.benchmark.soak: a short soak of every phase, and the replay check that can
tell a different episode."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from flapmav_env.benchmark import soak


def test_a_short_soak_of_every_phase_is_finite_and_replays():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("dm_env_rpc")
    results = soak.run_soak(9, vehicles=16, interval_s=0.5, progress=None)
    assert [(r.phase, r.autoreset) for r in results] == [
        ("vector", "next_step"), ("vector", "same_step"), ("vector", "disabled"), ("sb3", "same_step"), ("server", "next_step"),
    ]  # fmt: skip
    for r in results:
        per_step = (
            r.vehicles // soak.SERVER_CLIENTS if r.phase == "server" else r.vehicles
        )  # a client's world, or the batch
        assert r.env_steps > 0 and r.vehicle_steps == r.env_steps * per_step and r.sim_hours > 0, r
        assert r.nonfinite == 0 and r.replay_identical and r.replay_steps > 0, r
        assert r.rss_start_mb > 0 and r.rss_end_mb > 0
    server = results[-1]
    assert server.connections >= soak.SERVER_CLIENTS and server.server_rss_end_mb > 0
    rows = soak.rows(results)
    assert list(rows[0]) == list(soak.COLUMNS)
    assert soak.timeline(results) and set(soak.timeline(results)[0]) == set(soak.TIMELINE_COLUMNS)
    assert "| server | next_step | 16 |" in soak.markdown(results, 9)


def test_the_replay_tells_a_different_episode():
    rng = np.random.default_rng(0)
    r = soak.soak_vector("Hover", AutoresetMode.DISABLED, 8, 1.0, rng, 10.0, 0.0)
    assert r.replay_identical and r.episodes >= 0
    # The same events, one action changed: the replay must notice.
    from flapmav_env.envs import FlapMavVectorEnv

    env = FlapMavVectorEnv("Hover", 4)
    tracked = soak.Tracked(2)
    tracked.seeded(7, env.reset(seed=7)[0])
    actions = rng.uniform(-1, 1, (4, env.single_action_space.shape[0])).astype(np.float32)
    tracked.stepped(actions, *env.step(actions)[:4])
    assert soak.replay_vector("Hover", AutoresetMode.NEXT_STEP, tracked, {})
    tracked.events[-1][1][0] += 1e-3
    assert not soak.replay_vector("Hover", AutoresetMode.NEXT_STEP, tracked, {})


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"seconds": 0}, "seconds = 0"),
        ({"seconds": 1, "vehicles": 0}, "vehicles = 0"),
        ({"seconds": 1, "phases": ("gpu",)}, "phases"),
    ],
)
def test_bad_settings_are_named(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        soak.run_soak(**kwargs)
