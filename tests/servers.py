"""What the server's tests share: an in-process server on a free loopback port, world
settings, and a raw dm_env_rpc connection to it."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import grpc
import numpy as np
from dm_env_rpc.v1 import connection

from flapmav_env import env_id_of
from flapmav_env.serving import wire
from flapmav_env.serving.server import Limits, Security, Server, serve

HOVER = env_id_of("Hover")


def settings(task: str = HOVER, num_envs: int = 2, **more: Any) -> dict[str, Any]:
    """CreateWorld settings as tensors (``more``: more settings by name)."""
    out = {"task": wire.pack(np.str_(task)), "num_envs": wire.pack(np.int64(num_envs))}
    out.update({name: wire.pack(np.asarray(value)) for name, value in more.items()})
    return out


@contextlib.contextmanager
def running(limits: Limits = Limits(), security: Security = Security(), **kwargs: Any) -> Iterator[Server]:
    """A server on 127.0.0.1 (any free port) for the ``with`` block, stopped after it."""
    server = serve("127.0.0.1:0", limits=limits, security=security, **kwargs)
    try:
        yield server
    finally:
        server.stop(0)


def connect(address: str, timeout_s: float = 10.0) -> tuple[grpc.Channel, connection.Connection]:
    """dm_env_rpc's own connection over an insecure loopback channel."""
    channel = grpc.insecure_channel(address)
    grpc.channel_ready_future(channel).result(timeout=timeout_s)
    return channel, connection.Connection(channel)
