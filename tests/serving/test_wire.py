"""flapmav_env.serving.wire: the fast packing gives dm_env_rpc's own messages, unpacking follows
its rules (one -1 dimension, a broadcast scalar), the specs describe what the server
sends, and the size bound holds for a full response."""

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")

from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb  # noqa: E402
from dm_env_rpc.v1 import tensor_utils  # noqa: E402

from flapmav_env.envs import INFO_FIELDS, INFO_KIND  # noqa: E402
from flapmav_env.serving import wire  # noqa: E402
from flapmav_env.serving.server import Connection, Servicer  # noqa: E402
from tests.servers import settings  # noqa: E402

VALUES = [
    np.random.default_rng(0).normal(size=(3, 4)).astype(np.float32),
    np.random.default_rng(1).normal(size=7),
    np.array([True, False, True]),
    np.float32(2.5),
    np.float64(-1e300),
    np.int64(-3),
    np.array([1, 2**64 - 1], np.uint64),
    np.str_("FlapMAV-Hover-v4"),
    np.zeros((0, 5), np.float32),
]


@pytest.mark.parametrize("value", VALUES, ids=lambda v: f"{np.asarray(v).dtype}{np.shape(v)}")
def test_pack_gives_dm_env_rpcs_message_and_unpack_its_array(value):
    tensor = wire.pack(value)
    assert tensor == tensor_utils.pack_tensor(value)
    out = pb.Tensor()
    wire.pack(value, out)
    assert out == tensor
    got, want = wire.unpack(tensor), tensor_utils.unpack_tensor(tensor)
    assert np.array_equal(got, want) and np.asarray(got).dtype == np.asarray(want).dtype


def test_unpack_infers_one_dimension_and_broadcasts_a_scalar():
    t = wire.pack(np.arange(6, dtype=np.float32).reshape(2, 3))
    t.shape[:] = [-1, 3]
    assert wire.unpack(t).shape == (2, 3)
    t = wire.pack(np.float32(0.5))
    t.shape[:] = [4, 5]
    assert np.array_equal(wire.unpack(t), np.full((4, 5), 0.5, np.float32))
    t = wire.pack(np.arange(6, dtype=np.float32))
    t.shape[:] = [4, 5]
    with pytest.raises(ValueError):
        wire.unpack(t)


def test_the_specs_give_every_observation_its_dtype_and_shape():
    specs = wire.specs(4, 35, 5)
    assert list(specs.actions[wire.ACTION_UID].shape) == [4, 5]
    for uid, spec in specs.observations.items():
        name = wire.OBSERVATION_NAMES[uid - 1]
        assert spec.name == name and wire.OBSERVATION_UID[name] == uid
        assert tensor_utils.data_type_to_np_type(spec.dtype) == np.dtype(wire.OBSERVATION_DTYPE[name])
        assert list(spec.shape) == {
            "observation": [4, 35],
            "final_observation": [4, 35],
            "info_table": [4, len(INFO_FIELDS)],
        }.get(name, [4])
    for field in INFO_FIELDS:
        kind = {"float": np.float64, "bool": np.bool_, "int": np.int64}[INFO_KIND[field]]
        assert wire.OBSERVATION_DTYPE[f"info.{field}"] is kind


@pytest.mark.parametrize("n", [1, 64, 1000])
def test_the_size_bound_holds_for_a_full_response(n):
    servicer, conn = Servicer(), Connection(1, None, "test")
    name = servicer.respond(
        conn, pb.EnvironmentRequest(create_world=pb.CreateWorldRequest(settings=settings(num_envs=n)))
    ).create_world.world_name
    servicer.respond(conn, pb.EnvironmentRequest(join_world=pb.JoinWorldRequest(world_name=name)))
    all_uids = list(range(1, len(wire.OBSERVATION_NAMES) + 1))
    request = pb.EnvironmentRequest(step=pb.StepRequest(requested_observations=all_uids))
    servicer.respond(conn, request)
    request.step.actions[wire.ACTION_UID].CopyFrom(wire.pack(np.full((n, 5), 0.3, np.float32)))
    for _ in range(3):
        response = servicer.respond(conn, request)
        assert response.WhichOneof("payload") == "step"
        assert len(response.SerializeToString()) <= wire.response_bytes(n, 35)
