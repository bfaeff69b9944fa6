"""dm_env_rpc's tensors and specs for flapmav's batches, shared by the server and its clients.

A world of N vehicles speaks dm_env_rpc v1 with one action and a fixed set of observations
(uids and names below; the vehicles are the first dimension of every tensor):

===  =====================  =======  =======  =============================================================
uid  name                   dtype    shape    meaning
===  =====================  =======  =======  =============================================================
1    action (an action)     float32  [N, A]   the actions of all vehicles, in [-1, 1] (the envs' action table)
1    observation            float32  [N, D]   the observations (the envs' observation table)
2    reward                 float64  [N]      the rewards of the step
3    discount               float64  [N]      0 where the episode terminated (control lost), else 1
4    terminated             bool     [N]      the episode ended by losing control
5    truncated              bool     [N]      the episode ended at the end of the maneuver
6    final_observation      float32  [N, D]   the last observation of an episode that ended (SAME_STEP)
7    info_table             float64  [N, F]   the info table, a column per field of ``INFO_FIELDS`` (the
                                              envs' info, in one tensor: what the Python client asks for)
8..  info.<field>           per      [N]      each field of the info table alone: float64, bool or int64,
                            field             as ``INFO_KIND`` says; episode fields are 0 where no episode
                                              ended
===  =====================  =======  =======  =============================================================

The packing of floats, doubles and bools writes NumPy's bytes into the protobuf wire format
of dm_env_rpc's packed arrays directly (field 1 of ``FloatArray`` and its kin), which gives
the same message as ``dm_env_rpc.v1.tensor_utils.pack_tensor`` (tested) at a few per cent
of its cost; everything else goes through ``tensor_utils``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb
from dm_env_rpc.v1 import tensor_spec_utils, tensor_utils

from ..envs.steps import INFO_FIELDS, INFO_KIND, NUMPY_TYPE

ACTION_UID = 1
ACTION_NAME = "action"
#: The observations' names, in uid order from 1.
OBSERVATION_NAMES: tuple[str, ...] = (
    "observation",
    "reward",
    "discount",
    "terminated",
    "truncated",
    "final_observation",
    "info_table",
    *(f"info.{name}" for name in INFO_FIELDS),
)
OBSERVATION_UID: dict[str, int] = {name: uid for uid, name in enumerate(OBSERVATION_NAMES, start=1)}
#: The observations that are a step's buffers as they are: the field of
#: :class:`~flapmav_env.envs.steps.StepBuffers` each one sends (server) or fills (client).
BUFFER_OF: dict[str, str] = {
    "observation": "obs",
    "final_observation": "final_obs",
    "reward": "reward",
    "terminated": "terminated",
    "truncated": "truncated",
    "info_table": "info",
}
#: The NumPy dtype of each observation.
OBSERVATION_DTYPE: dict[str, Any] = {
    "observation": np.float32,
    "reward": np.float64,
    "discount": np.float64,
    "terminated": np.bool_,
    "truncated": np.bool_,
    "final_observation": np.float32,
    "info_table": np.float64,
    **{f"info.{name}": np.dtype(NUMPY_TYPE[INFO_KIND[name]]).type for name in INFO_FIELDS},
}
# Packed arrays whose wire form is NumPy's little-endian bytes: the Tensor's field name and
# the byte layout.
_RAW = {
    np.dtype(np.float32): ("floats", "<f4"),
    np.dtype(np.float64): ("doubles", "<f8"),
    np.dtype(np.bool_): ("bools", "u1"),
}


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def pack(array: Any, out: pb.Tensor | None = None) -> pb.Tensor:
    """A NumPy array as a dm_env_rpc ``Tensor`` of its dtype and shape: a new one, or
    written into ``out`` (an empty tensor, such as a new entry of a response's map)."""
    array = np.asarray(array)
    tensor = pb.Tensor() if out is None else out
    raw = _RAW.get(array.dtype)
    if raw is None:
        tensor.CopyFrom(tensor_utils.pack_tensor(array))
        return tensor
    field, layout = raw
    data = np.ascontiguousarray(array, dtype=layout).tobytes()
    getattr(tensor, field).MergeFromString(b"\x0a" + _varint(len(data)) + data)  # field 1, packed
    tensor.shape[:] = array.shape
    return tensor


_FAST = {"floats": np.float32, "doubles": np.float64, "bools": np.bool_}
#: The most elements a single value may broadcast to (dm_env_rpc's rule): 4 Mi, far above
#: any world's tensors, and a bound on what a few bytes of a request can make a server allocate.
MAX_BROADCAST = 2**22


def unpack(tensor: pb.Tensor) -> Any:
    """A ``Tensor`` as a NumPy array (a scalar for an empty shape), by dm_env_rpc's rules:
    one variable dimension (-1) is inferred, and a single value broadcasts to the shape (of
    at most ``MAX_BROADCAST`` elements). A shape that does not fit the payload is a ``ValueError``."""
    kind = tensor.WhichOneof("payload") or ""
    dtype = _FAST.get(kind)
    if dtype is None:
        flat = tensor_utils.unpack_proto(tensor)
    else:
        flat = np.array(getattr(tensor, kind).array, dtype=dtype)  # the buffer, copied once
    shape = list(tensor.shape)
    if shape and len(flat) == 1 and math.prod(max(d, 1) for d in shape) > MAX_BROADCAST:
        raise ValueError(
            f"shape = {shape}: a single value broadcasts to at most MAX_BROADCAST = {MAX_BROADCAST} elements"
        )
    return tensor_utils.reshape_array(flat, shape)


def action_spec(num_envs: int, action_dim: int) -> pb.TensorSpec:
    """The spec of the action: float32 [N, A] in [-1, 1]."""
    spec = pb.TensorSpec(name=ACTION_NAME, shape=[num_envs, action_dim], dtype=pb.DataType.FLOAT)
    tensor_spec_utils.set_bounds(spec, minimum=-1.0, maximum=1.0)
    return spec


def observation_specs(num_envs: int, obs_dim: int) -> dict[int, pb.TensorSpec]:
    """The specs of the observations by uid (the table above)."""
    specs = {}
    for name, uid in OBSERVATION_UID.items():
        shape = {
            "observation": [num_envs, obs_dim],
            "final_observation": [num_envs, obs_dim],
            "info_table": [num_envs, len(INFO_FIELDS)],
        }.get(name, [num_envs])
        spec = pb.TensorSpec(name=name, shape=shape, dtype=tensor_utils.np_type_to_data_type(OBSERVATION_DTYPE[name]))
        if name == "discount":
            tensor_spec_utils.set_bounds(spec, minimum=0.0, maximum=1.0)
        specs[uid] = spec
    return specs


def specs(num_envs: int, obs_dim: int, action_dim: int) -> pb.ActionObservationSpecs:
    """The specs a world of ``num_envs`` vehicles sends on JoinWorld and Reset."""
    return pb.ActionObservationSpecs(
        actions={ACTION_UID: action_spec(num_envs, action_dim)}, observations=observation_specs(num_envs, obs_dim)
    )


def response_bytes(num_envs: int, obs_dim: int) -> int:
    """An upper bound of the size of a step's response with every observation requested."""
    per_vehicle = (
        2 * 4 * obs_dim + 8 * 2 + 2 + 8 * len(INFO_FIELDS) + 10 * len(INFO_FIELDS)
    )  # floats, doubles, bools, the table, varint int64s
    return num_envs * per_vehicle + 64 * len(OBSERVATION_NAMES) + 64
