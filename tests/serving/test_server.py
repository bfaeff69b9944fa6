"""flapmav_env.serving.server: worlds, the sequence, malformed requests, isolation between clients,
disconnects, idle time, limits and security. DeepMind's compliance suite is
tests/serving/test_server_compliance.py; the Gymnasium clients are tests/serving/test_remote.py.

Every server here listens on 127.0.0.1 and is stopped by the test that started it.
Needs the ``server`` extra; `make test` installs it."""

import subprocess
import threading
import time

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")

import grpc  # noqa: E402
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # noqa: E402
from dm_env_rpc.v1.error import DmEnvRpcError  # noqa: E402
from google.rpc import code_pb2  # noqa: E402

from flapmav_env import FlapMavVectorEnv  # noqa: E402
from flapmav_env.envs import INFO_FIELDS  # noqa: E402
from flapmav_env.serving import wire  # noqa: E402
from flapmav_env.serving.server import Limits, Security, is_loopback, serve  # noqa: E402
from tests.servers import HOVER, connect, running, settings  # noqa: E402

ALL = list(range(1, len(wire.OBSERVATION_NAMES) + 1))


def observations(response):
    return {wire.OBSERVATION_NAMES[uid - 1]: wire.unpack(t) for uid, t in response.observations.items()}


def joined(conn, **world):
    name = conn.send(pb.CreateWorldRequest(settings=settings(**world))).world_name
    specs = conn.send(pb.JoinWorldRequest(world_name=name)).specs
    return name, specs


def step(conn, actions, uids=ALL):
    request = pb.StepRequest(requested_observations=uids)
    if actions is not None:
        request.actions[wire.ACTION_UID].CopyFrom(wire.pack(actions))
    return observations(conn.send(request))


def refused(conn, request):
    with pytest.raises(DmEnvRpcError) as err:
        conn.send(request)
    return err.value


def test_specs_name_every_tensor_with_its_shape_dtype_and_bounds():
    with running() as server:
        _, conn = connect(server.address)
        _, specs = joined(conn, num_envs=3)
        action = specs.actions[wire.ACTION_UID]
        assert (action.name, list(action.shape), action.dtype) == ("action", [3, 5], pb.DataType.FLOAT)
        assert (action.min.floats.array[0], action.max.floats.array[0]) == (-1.0, 1.0)
        names = {uid: spec.name for uid, spec in specs.observations.items()}
        assert names == dict(enumerate(wire.OBSERVATION_NAMES, start=1))
        obs = specs.observations[wire.OBSERVATION_UID["observation"]]
        assert list(obs.shape) == [3, FlapMavVectorEnv("Hover", 1).obs_dim]
        assert {f"info.{f}" for f in INFO_FIELDS} <= set(names.values())


def test_the_first_step_returns_the_reset_and_the_next_steps_equal_the_local_batch():
    local = FlapMavVectorEnv("Hover", 3, duration_s=0.2, w_energy=1.5)
    expected, _ = local.reset(seed=7)
    rng = np.random.default_rng(0)
    with running() as server:
        _, conn = connect(server.address)
        joined(conn, num_envs=3, seed=7, duration_s=0.2, w_energy=1.5)
        first = step(conn, None)
        assert np.array_equal(first["observation"], expected)
        assert not first["terminated"].any() and (first["reward"] == 0).all() and (first["discount"] == 1).all()
        ended = False
        for _ in range(30):  # 0.2 s episodes of 20 ms cycles: through an episode's end and the reset after it
            a = rng.uniform(-0.5, 0.5, (3, 5)).astype(np.float32)
            got = step(conn, a)
            local.step_arrays(a)
            assert np.array_equal(got["observation"], local.buffers.obs)
            assert np.array_equal(got["final_observation"], local.buffers.final_obs)
            assert np.array_equal(got["reward"], local.buffers.reward)
            assert np.array_equal(got["truncated"], local.buffers.truncated) and np.array_equal(
                got["terminated"], local.buffers.terminated
            )
            assert np.array_equal(got["discount"], np.where(local.buffers.terminated, 0.0, 1.0))
            assert np.array_equal(got["info_table"], local.buffers.info)
            for j, field in enumerate(INFO_FIELDS):
                assert np.array_equal(got[f"info.{field}"].astype(np.float64), local.buffers.info[:, j]), field
            ended |= bool(local.buffers.truncated.any())
        assert ended


def test_reset_takes_seeds_per_vehicle_and_a_mask():
    local = FlapMavVectorEnv("Hover", 3, autoreset_mode="Disabled")
    local.reset(seed=[10, 11, 12])
    with running() as server:
        _, conn = connect(server.address)
        joined(conn, num_envs=3, autoreset_mode="disabled")
        conn.send(pb.ResetRequest(settings={"seed": wire.pack(np.array([10, 11, 12], np.uint64))}))
        assert np.array_equal(step(conn, None)["observation"], local.buffers.obs)
        a = np.zeros((3, 5), np.float32)
        step(conn, a)
        local.step_arrays(a)
        mask = np.array([False, True, False])
        conn.send(
            pb.ResetRequest(
                settings={"seed": wire.pack(np.array([0, 99, 0], np.uint64)), "reset_mask": wire.pack(mask)}
            )
        )
        local.reset(seed=[0, 99, 0], options={"reset_mask": mask})
        assert np.array_equal(step(conn, None)["observation"], local.buffers.obs)


MALFORMED = {
    "wrong shape": (lambda: wire.pack(np.zeros((2, 4), np.float32)), "shape"),
    "wrong dtype": (lambda: wire.pack(np.zeros((2, 5), np.float64)), "float32"),
    "NaN": (lambda: wire.pack(np.full((2, 5), np.nan, np.float32)), "NaN"),
    "out of range": (lambda: wire.pack(np.full((2, 5), 1.5, np.float32)), "allowed range"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_a_malformed_action_is_refused_by_name_and_changes_nothing(case):
    make, words = MALFORMED[case]
    local = FlapMavVectorEnv("Hover", 2)
    local.reset(seed=1)
    with running() as server:
        _, conn = connect(server.address)
        joined(conn, seed=1)
        step(conn, None)
        request = pb.StepRequest(requested_observations=[1])
        request.actions[wire.ACTION_UID].CopyFrom(make())
        err = refused(conn, request)
        assert err.code == code_pb2.INVALID_ARGUMENT and "action" in err.message and words in err.message
        a = np.full((2, 5), 0.25, np.float32)  # the world is where it was: the next step is the local one
        local.step_arrays(a)
        assert np.array_equal(step(conn, a, [1])["observation"], local.buffers.obs)


def test_requests_out_of_place_are_refused_with_the_protocols_status():
    with running() as server:
        _, conn = connect(server.address)
        err = refused(conn, pb.StepRequest())
        assert err.code == code_pb2.FAILED_PRECONDITION and "before JoinWorld" in err.message
        assert refused(conn, pb.JoinWorldRequest(world_name="world-nope")).code == code_pb2.NOT_FOUND
        assert refused(conn, pb.DestroyWorldRequest(world_name="world-nope")).code == code_pb2.NOT_FOUND
        assert refused(conn, pb.ResetWorldRequest(world_name="world-nope")).code == code_pb2.NOT_FOUND
        name, _ = joined(conn)
        step(conn, None)
        err = refused(conn, pb.StepRequest(requested_observations=[999]))
        assert "999" in err.message
        assert "no action" in refused(conn, pb.StepRequest()).message
        err = refused(conn, pb.ResetRequest(settings={"sed": wire.pack(np.int64(1))}))
        assert err.code == code_pb2.INVALID_ARGUMENT and "'sed'" in err.message
        err = refused(conn, pb.ResetRequest(settings={"reset_mask": wire.pack(np.array([True]))}))
        assert "reset_mask" in err.message and "[2]" in err.message
        from google.protobuf import any_pb2

        assert refused(conn, any_pb2.Any()).code == code_pb2.UNIMPLEMENTED  # extensions


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"num_envs": 0}, "'num_envs' = 0 is outside the allowed range [1, 4096]"),
        ({"num_envs": 2.5}, "'num_envs'"),
        ({"task": "FlapMAV-Hover-v1"}, "'task'"),
        ({"w_energy": -1.0}, "w_energy"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"actuation": "rockets"}, "actuation"),
        ({"params.no_such_field": 1.0}, "no_such_field"),
        ({"gains": "/etc/passwd"}, "reserved"),
        ({"seed": -3}, "'seed'"),
    ],
)
def test_settings_out_of_range_are_refused_by_name(bad, words):
    with running() as server:
        _, conn = connect(server.address)
        base = {"task": HOVER, "num_envs": 2}
        base.update(bad)
        task, num_envs = base.pop("task"), base.pop("num_envs")
        request = pb.CreateWorldRequest(settings=settings(task, 0, **base))
        request.settings["num_envs"].CopyFrom(wire.pack(np.asarray(num_envs)))
        err = refused(conn, request)
        assert err.code == code_pb2.INVALID_ARGUMENT and words in err.message, err.message
        assert server.servicer.world_count == 0


def test_a_generic_clients_create_world_with_no_settings_starts_one_hovering_vehicle():
    # dm_env_rpc's own helper, as a client that knows nothing of flapmav calls it: it was
    # refused with "CreateWorld needs the setting 'task'".
    from dm_env_rpc.v1 import dm_env_adaptor

    local = FlapMavVectorEnv("Hover", 1)
    with running() as server:
        _, conn = connect(server.address)
        env, world = dm_env_adaptor.create_and_join_world(conn, create_world_settings={}, join_world_settings={})
        try:
            assert env.action_spec()["action"].shape == (1, local.action_dim)
            assert env.reset().observation["observation"].shape == (1, local.obs_dim)
            # The zero action is hover: the vehicle stays within centimetres of the origin.
            zero = np.zeros((1, local.action_dim), np.float32)
            for _ in range(10):
                obs = env.step({"action": zero}).observation["observation"]
                assert np.abs(obs[0, :3]).max() < 0.1, obs[0, :3]
        finally:
            env.close()
            conn.send(pb.DestroyWorldRequest(world_name=world))


def test_environment_arguments_and_vehicle_fields_reach_the_world():
    params = {"m_body": 0.0042}
    local = FlapMavVectorEnv("Hover", 2, actuation="scfm", preview_s=[0.1, 0.3, 0.6], params=params)
    local.reset(seed=4)
    with running() as server:
        _, conn = connect(server.address)
        request = pb.CreateWorldRequest(
            settings=settings(num_envs=2, seed=4, actuation="scfm", preview_s=np.array([0.1, 0.3, 0.6]))
        )
        request.settings["params.m_body"].CopyFrom(wire.pack(np.float64(0.0042)))
        name = conn.send(request).world_name
        specs = conn.send(pb.JoinWorldRequest(world_name=name)).specs
        assert list(specs.actions[wire.ACTION_UID].shape) == [2, local.action_dim]  # SCFM: 4 commands
        assert np.array_equal(step(conn, None, [1])["observation"], local.buffers.obs)
        a = np.full((2, local.action_dim), 0.1, np.float32)
        local.step_arrays(a)
        assert np.array_equal(step(conn, a, [1])["observation"], local.buffers.obs)


def test_one_clients_bad_requests_do_not_reach_another_clients_world():
    local = FlapMavVectorEnv("Hover", 2)
    local.reset(seed=5)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.5, 0.5, (200, 2, 5)).astype(np.float32)
    with running() as server:
        _, good = connect(server.address)
        _, bad = connect(server.address)
        joined(good, seed=5)
        step(good, None, [1])
        bad_world, _ = joined(bad)
        step(bad, None, [1])
        stop = threading.Event()

        def hammer():
            request = pb.StepRequest()
            request.actions[wire.ACTION_UID].CopyFrom(wire.pack(np.full((2, 5), np.nan, np.float32)))
            while not stop.is_set():
                for r in (request, pb.JoinWorldRequest(world_name="x"), pb.DestroyWorldRequest(world_name="x")):
                    with pytest.raises(DmEnvRpcError):
                        bad.send(r)

        thread = threading.Thread(target=hammer)
        thread.start()
        try:
            for a in actions:
                local.step_arrays(a)
                assert np.array_equal(step(good, a, [1, 2])["observation"], local.buffers.obs)
        finally:
            stop.set()
            thread.join(10)


def test_a_client_that_disconnects_mid_episode_frees_its_world_and_others_go_on():
    with running() as server:
        _, other = connect(server.address)
        joined(other)
        step(other, None, [1])
        channel, gone = connect(server.address)
        joined(gone, num_envs=8)
        step(gone, None, [1])
        step(gone, np.zeros((8, 5), np.float32), [1])
        assert server.servicer.world_count == 2
        channel.close()  # no LeaveWorld, no DestroyWorld: the client just goes
        deadline = time.monotonic() + 10
        while server.servicer.world_count != 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert server.servicer.world_count == 1 and server.servicer.connection_count == 1
        for _ in range(5):
            step(other, np.zeros((2, 5), np.float32), [1])


def test_a_world_is_joined_by_one_connection_and_destroyed_by_its_own():
    with running() as server:
        _, owner = connect(server.address)
        _, other = connect(server.address)
        name, _ = joined(owner)
        assert refused(other, pb.JoinWorldRequest(world_name=name)).code == code_pb2.FAILED_PRECONDITION
        assert refused(other, pb.DestroyWorldRequest(world_name=name)).code == code_pb2.PERMISSION_DENIED
        assert refused(other, pb.ResetWorldRequest(world_name=name)).code == code_pb2.PERMISSION_DENIED
        owner.send(pb.LeaveWorldRequest())
        other.send(pb.JoinWorldRequest(world_name=name))  # free again: anyone may join it
        other.send(pb.ResetWorldRequest(world_name=name))  # and reset it while joined
        assert refused(owner, pb.DestroyWorldRequest(world_name=name)).code == code_pb2.FAILED_PRECONDITION
        other.send(pb.LeaveWorldRequest())
        owner.send(pb.DestroyWorldRequest(world_name=name))
        assert server.servicer.world_count == 0


def test_limits_on_worlds_vehicles_connections_and_message_size():
    limits = Limits(max_connections=2, max_worlds=2, max_vehicles=16, max_message_bytes=2**12)
    with running(limits) as server:
        _, conn = connect(server.address)
        err = refused(conn, pb.CreateWorldRequest(settings=settings(num_envs=17)))
        assert "[1, 16]" in err.message and "max_vehicles" in err.message
        err = refused(
            conn, pb.CreateWorldRequest(settings=settings(num_envs=16))
        )  # 16 vehicles' responses exceed 4 KiB
        assert err.code == code_pb2.RESOURCE_EXHAUSTED and "max_message_bytes" in err.message
        conn.send(pb.CreateWorldRequest(settings=settings(num_envs=2)))
        conn.send(pb.CreateWorldRequest(settings=settings(num_envs=2)))
        err = refused(conn, pb.CreateWorldRequest(settings=settings(num_envs=2)))
        assert err.code == code_pb2.RESOURCE_EXHAUSTED and "max_worlds = 2" in err.message
        second = connect(server.address)  # kept: a dropped channel would end its stream
        second[1].send(pb.LeaveWorldRequest())
        _, third = connect(server.address)
        with pytest.raises(grpc.RpcError) as rpc:
            third.send(pb.LeaveWorldRequest())
        assert rpc.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
        request = pb.StepRequest()
        request.actions[1].CopyFrom(wire.pack(np.zeros(2**13, np.float32)))  # 32 KiB
        with pytest.raises(grpc.RpcError) as rpc:
            conn.send(request)
        assert rpc.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED


def test_an_idle_connection_is_closed_and_its_worlds_destroyed():
    with running(Limits(idle_timeout_s=0.5)) as server:
        _, conn = connect(server.address)
        joined(conn)
        assert server.servicer.world_count == 1
        time.sleep(2.0)
        assert server.servicer.world_count == 0 and server.servicer.connection_count == 0
        with pytest.raises(grpc.RpcError) as rpc:
            conn.send(pb.StepRequest())
        assert rpc.value.code() == grpc.StatusCode.CANCELLED


def test_bad_limits_are_named():
    with pytest.raises(ValueError, match=r"max_worlds = 0 is outside the allowed range"):
        Limits(max_worlds=0)
    with pytest.raises(ValueError, match=r"idle_timeout_s = -1"):
        Limits(idle_timeout_s=-1)


def test_the_loopback_is_the_default_and_anything_else_needs_a_flag_tls_and_a_token(tmp_path):
    assert is_loopback("127.0.0.1:1") and is_loopback("[::1]:1") and is_loopback("localhost:1")
    assert not is_loopback("0.0.0.0:1") and not is_loopback("[::]:1") and not is_loopback("10.1.2.3:1")
    with pytest.raises(ValueError, match="needs allow_remote"):
        serve("0.0.0.0:0")
    with pytest.raises(ValueError, match="needs TLS"):
        serve("0.0.0.0:0", allow_remote=True, security=Security(token="t" * 32))
    with pytest.raises(ValueError, match="at least 16"):
        Security(token="short")
    with pytest.raises(ValueError, match="both"):
        Security(tls_cert=tmp_path / "cert.pem")


def _certificate(tmp_path):
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "1",
            "-subj",
            "/CN=localhost",
            "-addext",
            "subjectAltName=DNS:localhost,IP:127.0.0.1",
            "-keyout",
            str(key),
            "-out",
            str(cert),
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return cert, key


def test_tls_and_a_token_checked_on_every_call(tmp_path):
    from flapmav_env.serving.remote import RemoteConnection

    cert, key = _certificate(tmp_path)
    token = "s3cret-token-0123456789"
    with running(security=Security(tls_cert=cert, tls_key=key, token=token)) as server:
        assert server.secure
        good = RemoteConnection(server.address, token=token, root_certificates=cert, timeout_s=10)
        name = good.send(pb.CreateWorldRequest(settings=settings())).world_name
        for wrong in (None, "s3cret-token-0123456780"):
            conn = RemoteConnection(server.address, token=wrong, root_certificates=cert, timeout_s=10)
            with pytest.raises(ConnectionError, match="UNAUTHENTICATED"):
                conn.send(pb.JoinWorldRequest(world_name=name))
        with pytest.raises(ConnectionError):  # no TLS: no connection at all
            RemoteConnection(server.address, token=token, timeout_s=2).send(pb.LeaveWorldRequest())
        good.send(pb.JoinWorldRequest(world_name=name))
        good.close()
