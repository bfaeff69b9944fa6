"""flapmav_env.serving.remote: the Gymnasium envs over a server equal the local ones bit for bit,
pass Gymnasium's checker, train under SB3 and RLlib, work under dm_env_rpc's own
dm_env adaptor, and fail with a clear error, never a hang, when the server dies, stops
answering or restarts.

Servers listen on 127.0.0.1 only and are stopped by the tests that started them, by id.
Needs the ``server`` extra (and ``train``, ``scale`` for the trainers); `make test` installs them."""

import os
import signal
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from flapmav_env import FlapMavEnv, FlapMavVectorEnv  # noqa: E402
from flapmav_env.envs import REMOTE_ID  # noqa: E402
from flapmav_env.serving.remote import RemoteConnection, RemoteEnv, RemoteVectorEnv  # noqa: E402
from flapmav_env.serving.server import ServerProcess  # noqa: E402
from tests.servers import HOVER, running  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def server():
    with running() as s:
        yield s


def assert_same(got, want):
    for g, w in zip(got[:4], want[:4]):
        assert np.array_equal(g, w) and np.asarray(g).dtype == np.asarray(w).dtype
    assert got[4].keys() == want[4].keys()
    for key, value in want[4].items():
        if isinstance(value, np.ndarray) and value.dtype == object:  # final_obs
            assert all(np.array_equal(a, b) for a, b in zip(got[4][key], value) if b is not None)
        elif isinstance(value, dict):  # final_info
            assert value.keys() == got[4][key].keys()
            for k in value:
                assert np.array_equal(got[4][key][k], value[k]), k
        else:
            assert np.array_equal(got[4][key], value) and got[4][key].dtype == value.dtype, key


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_the_remote_vector_env_equals_the_local_one_bit_for_bit(server, mode):
    kwargs = {"duration_s": 0.3, "w_energy": 4.0, "init_lateral": True, "params": {"m_body": 0.0041}}
    local = FlapMavVectorEnv("Hover", 6, autoreset_mode=mode, **kwargs)
    remote = RemoteVectorEnv(server.address, HOVER, 6, autoreset_mode=mode, **kwargs)
    try:
        assert remote.single_observation_space == local.single_observation_space
        assert remote.single_action_space == local.single_action_space
        for seed in (11, [5, 4, 3, 2, 1, 0]):
            got, want = remote.reset(seed=seed), local.reset(seed=seed)
            assert np.array_equal(got[0], want[0]) and got[1] == want[1]
            rng = np.random.default_rng(0)
            ended = 0
            for _ in range(40):  # two episodes and more of 0.3 s, with the autoreset between
                a = rng.uniform(-0.6, 0.6, (6, 5)).astype(np.float32)
                want = local.step(a)
                assert_same(remote.step(a), want)
                ended += int(np.count_nonzero(want[2] | want[3]))
            assert ended >= 6
    finally:
        remote.close()


def test_reset_masks_under_disabled_autoreset_equal_the_local_ones(server):
    local = FlapMavVectorEnv("Square", 3, autoreset_mode="Disabled", duration_s=0.1)
    remote = RemoteVectorEnv(server.address, "FlapMAV-Square-v4", 3, autoreset_mode="Disabled", duration_s=0.1)
    try:
        assert np.array_equal(remote.reset(seed=2)[0], local.reset(seed=2)[0])
        a = np.zeros((3, 5), np.float32)
        while not local.buffers.truncated.all():  # to the end of every episode
            assert_same(remote.step(a), local.step(a))
        mask = np.array([True, False, True])
        got = remote.reset(seed=[7, 8, 9], options={"reset_mask": mask})
        assert np.array_equal(got[0], local.reset(seed=[7, 8, 9], options={"reset_mask": mask})[0])
        with pytest.raises(ValueError) as near:  # vehicle 1 was not reset
            local.step(a)
        with pytest.raises(ValueError) as far:
            remote.step(a)
        assert str(far.value) == str(near.value)
        remote.reset(seed=[0, 1, 0], options={"reset_mask": ~mask})
        local.reset(seed=[0, 1, 0], options={"reset_mask": ~mask})
        assert_same(remote.step(a), local.step(a))
    finally:
        remote.close()


def test_the_remote_env_equals_the_local_one_and_passes_the_checker(server):
    local = FlapMavEnv("Circle", duration_s=0.2)
    remote = RemoteEnv(server.address, "FlapMAV-Circle-v4", duration_s=0.2)
    try:
        check_env(remote, skip_render_check=True)
        for seed in (0, 1):
            o1, _ = remote.reset(seed=seed)
            o2, _ = local.reset(seed=seed)
            assert np.array_equal(o1, o2)
            rng = np.random.default_rng(seed)
            done = False
            while not done:
                a = rng.uniform(-0.5, 0.5, 5).astype(np.float32)
                got, want = remote.step(a), local.step(a)
                assert np.array_equal(got[0], want[0]) and got[1:4] == want[1:4] and got[4] == want[4]
                done = want[2] or want[3]
    finally:
        remote.close()


def test_the_registered_id_makes_both(server):
    env = gym.make(REMOTE_ID, address=server.address, task=HOVER)
    venv = gym.make_vec(
        REMOTE_ID, num_envs=3, vectorization_mode="vector_entry_point", address=server.address, task=HOVER
    )
    try:
        assert env.reset(seed=0)[0].shape == (FlapMavEnv().observation_space.shape[0],)
        assert venv.reset(seed=0)[0].shape == (3, FlapMavEnv().observation_space.shape[0])
        assert server.servicer.world_count >= 2
    finally:
        env.close()
        venv.close()


def test_errors_read_as_the_local_envs_do(server):
    with pytest.raises(ValueError, match="w_energy"):
        RemoteVectorEnv(server.address, HOVER, 2, w_energy=-1.0)
    with pytest.raises(ValueError, match="'task'"):
        RemoteVectorEnv(server.address, "FlapMAV-Nope-v4", 2)
    venv = RemoteVectorEnv(server.address, HOVER, 2)
    try:
        venv.reset(seed=0)
        with pytest.raises(ValueError, match="NaN"):
            venv.step(np.full((2, 5), np.nan, np.float32))
        with pytest.raises(ValueError, match="shape"):
            venv.step(np.zeros((3, 5), np.float32))
        with pytest.raises(ValueError, match="all its vehicles or none"):
            venv.reset(seed=[1, None])
        venv.step(np.zeros((2, 5), np.float32))  # still fine
    finally:
        venv.close()
    with pytest.raises(RuntimeError, match="after close"):
        venv.step(np.zeros((2, 5), np.float32))


def test_a_second_thread_is_refused_while_one_steps_or_resets(server):
    import threading

    venv = RemoteVectorEnv(server.address, HOVER, 2)
    try:
        venv.reset(seed=1)
        held, release = threading.Event(), threading.Event()

        def hold():  # the state a step in another thread is in, for as long as the test needs
            with venv._one_thread("step"):
                held.set()
                release.wait(10)

        other = threading.Thread(target=hold)
        other.start()
        held.wait(10)
        try:
            with pytest.raises(RuntimeError, match="in use by another thread"):
                venv.step_arrays(np.zeros((2, venv.action_dim), np.float32))
            with pytest.raises(RuntimeError, match="in use by another thread"):
                venv.reset(seed=1)
        finally:
            release.set()
            other.join()
        venv.step(np.zeros((2, venv.action_dim), np.float32))  # free again
    finally:
        venv.close()


def test_a_dead_server_is_a_clear_error_and_a_restarted_one_serves_again():
    with ServerProcess() as first:
        address = first.address
        venv = RemoteVectorEnv(address, HOVER, 4, timeout_s=10)
        venv.reset(seed=0)
        venv.step(np.zeros((4, 5), np.float32))
        first.process.kill()  # no clean shutdown
        first.process.wait(10)
        started = time.monotonic()
        with pytest.raises(ConnectionError, match=f"lost the flapmav server at {address}"):
            venv.step(np.zeros((4, 5), np.float32))
        assert time.monotonic() - started < 10
        venv.close()  # after the server is gone: no error, no hang
    with pytest.raises(ConnectionError, match="no flapmav server answered"):
        RemoteVectorEnv(address, HOVER, 4, timeout_s=1)
    with ServerProcess(address=address) as second:  # the same port, a new server
        venv = RemoteVectorEnv(second.address, HOVER, 4, timeout_s=10)
        local = FlapMavVectorEnv("Hover", 4)
        assert np.array_equal(venv.reset(seed=0)[0], local.reset(seed=0)[0])
        venv.close()


def test_a_server_that_stops_answering_times_out():
    with ServerProcess() as frozen:
        venv = RemoteVectorEnv(frozen.address, HOVER, 2, timeout_s=1.0)
        venv.reset(seed=0)
        os.kill(frozen.process.pid, signal.SIGSTOP)
        try:
            started = time.monotonic()
            with pytest.raises(TimeoutError, match="did not answer within timeout_s = 1.0 s"):
                venv.step(np.zeros((2, 5), np.float32))
            assert time.monotonic() - started < 5
        finally:
            os.kill(frozen.process.pid, signal.SIGCONT)
        venv.close()


def test_dm_env_rpcs_own_adaptor_flies_a_world(server):
    from dm_env_rpc.v1 import dm_env_adaptor

    from flapmav_env.serving import wire

    connection = RemoteConnection(server.address)
    try:
        env, world = dm_env_adaptor.create_and_join_world(
            connection,
            create_world_settings={"task": HOVER, "num_envs": np.int64(3), "seed": np.int64(0)},
            join_world_settings={},
        )
        first = env.reset()  # a Reset without a seed: the streams the creation seeded go on
        local = FlapMavVectorEnv("Hover", 3)
        local.reset(seed=0)
        assert np.array_equal(first.observation["observation"], local.reset()[0])
        a = np.full((3, 5), 0.2, np.float32)
        step = env.step({wire.ACTION_NAME: a})
        local.step_arrays(a)
        assert np.array_equal(step.observation["observation"], local.buffers.obs)
        assert np.array_equal(step.reward, local.buffers.reward)
        assert np.array_equal(step.observation["info"]["energy_J"], local.buffers.info[:, 4])
        env.close()
    finally:
        connection.close()


def test_sb3_trains_through_the_remote_vector_env(server, tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from flapmav_env.envs.sb3 import FlapMavVecEnv

    venv = VecNormalize(FlapMavVecEnv(REMOTE_ID, 4, address=server.address, task=HOVER, duration_s=0.2))
    local = VecNormalize(FlapMavVecEnv(HOVER, 4, duration_s=0.2))
    models = []
    for env in (venv, local):
        model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
        model.learn(256)
        models.append(model)
        env.close()
    remote_params, local_params = (m.policy.state_dict() for m in models)
    assert all(
        np.array_equal(remote_params[k].numpy(), local_params[k].numpy()) for k in local_params
    )  # the same training, bit for bit


def test_rllib_trains_through_the_remote_vector_env(server):
    pytest.importorskip("ray")
    import ray

    from flapmav_env.envs import rllib
    from flapmav_env.learn.config import train_config
    from tests.training.small import OVERRIDES

    remote = [f"env_id={REMOTE_ID!r}", f"env.address={server.address!r}", f"env.task={HOVER!r}"]
    cfg = train_config(ROOT / "training" / "configs" / "hover.toml", [*OVERRIDES, *remote])
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        algo = rllib.build_algorithm(cfg, seed=0)  # training/train_rllib.py's own path
        result = algo.train()
        algo.stop()
    finally:
        ray.shutdown()
    assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 256
    assert np.isfinite(result["learners"]["default_policy"]["total_loss"])


def test_remote_runner_envs_seed_like_local_runners(server):
    from flapmav_env.envs import rllib

    for worker in (0, 3):
        local = rllib.make_runner_env({"task": "Hover", "num_envs": 4, "worker_index": worker})
        remote = rllib.make_runner_env(
            {"server": True, "address": server.address, "task": HOVER, "num_envs": 4, "worker_index": worker}
        )
        try:
            assert np.array_equal(remote.reset(seed=5 + worker)[0], local.reset(seed=5 + worker)[0])
        finally:
            remote.close()


def test_train_ppo_trains_on_a_server_and_evaluate_scores_it_as_its_task(server, tmp_path, run_train):
    pytest.importorskip("stable_baselines3")
    import json

    from flapmav_env.study.evaluation import learned_agent

    remote = [
        "--set",
        f"env_id={REMOTE_ID!r}",
        "--set",
        f"env.address={server.address!r}",
        "--set",
        f"env.task={HOVER!r}",
    ]
    run_train(tmp_path / "run", 1024, *remote)
    meta = json.loads((tmp_path / "run" / "train_meta.json").read_text())
    assert meta["env_id"] == REMOTE_ID
    agent = learned_agent(tmp_path / "run")
    assert agent.name == "PPO-MIM w2 (Hover)" and "address" not in agent.env_kwargs


def test_eight_clients_at_once_each_fly_their_own_world_exactly():
    """The load of the issue (8 clients x 64 vehicles x 1,000 steps) against a served
    process, as a test of correctness: every client's every observation equals the local
    env's under its own seed and actions. Bounded: each call has a 60 s deadline."""
    import threading

    clients, vehicles, steps = 8, 64, 1000
    failures = []

    def fly(i, address):
        try:
            rng = np.random.default_rng(100 + i)
            remote = RemoteVectorEnv(address, HOVER, vehicles, timeout_s=60, duration_s=1.0)
            local = FlapMavVectorEnv("Hover", vehicles, threads=1, duration_s=1.0)
            try:
                same = np.array_equal(remote.reset(seed=i)[0], local.reset(seed=i)[0])
                for _ in range(steps):
                    a = rng.uniform(-0.5, 0.5, (vehicles, 5)).astype(np.float32)
                    remote.step_arrays(a)
                    local.step_arrays(a)
                    same &= np.array_equal(remote.buffers.obs, local.buffers.obs) and np.array_equal(
                        remote.buffers.reward, local.buffers.reward
                    )
                if not same:
                    failures.append(f"client {i} differs from its local env")
            finally:
                remote.close()
        except Exception as e:  # reported below, with the client
            failures.append(f"client {i}: {e!r}")

    with ServerProcess() as server:
        threads = [threading.Thread(target=fly, args=(i, server.address)) for i in range(clients)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(300)
        assert not any(t.is_alive() for t in threads)
    assert failures == []
