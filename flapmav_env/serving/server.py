"""flapmav as an environment server: DeepMind's dm_env_rpc v1 over gRPC (``flapmav serve``).

A client creates a **world**, one batch of N vehicles flying a task
(:class:`flapmav_env.envs.FlapMavVectorEnv` in this process), joins it, and steps all N
vehicles with one ``Step`` request, so the gRPC cost is paid once per batch. The tensors,
their uids and specs are :mod:`flapmav_env.serving.wire`'s.

**CreateWorld** settings (scalar tensors unless said):

- ``task`` (string, optional): a registered flapmav id, e.g. ``"FlapMAV-Square-v4"``
  (default: the environments' default task, ``FlapMAV-Hover-v4``);
- ``num_envs`` (integer, optional): the vehicles, 1 (the default) to the server's
  ``max_vehicles``; a generic client's CreateWorld with no settings starts one vehicle
  hovering;
- ``seed`` (integer, optional): seeds the first episodes, vehicle i with seed + i;
- ``autoreset_mode`` (string, optional): ``"next_step"`` (the default), ``"same_step"`` or
  ``"disabled"``, as Gymnasium's vector envs;
- any other environment argument by its name (the envs' argument table: ``w_energy``,
  ``duration_s``, ``actuation``, ...; a 1-D tensor for a list such as ``preview_s``), and
  ``params.<field>`` for a field of the vehicle (:class:`flapmav_env.Params`). Their
  defaults and allowed ranges are the environments' own, and a bad one is refused with the
  environments' message. ``render_mode``, ``threads``, ``copy`` and ``gains`` are not
  settings: a server renders nothing, chooses its threads, and reads no client's files.

**The sequence.** After JoinWorld, Reset or a ResetWorld of the joined world, the next Step
starts a sequence: its actions are ignored and it returns the observations of the reset
vehicles (reward 0, flags false, info 0), as dm_env_rpc prescribes. Every other Step
checks the action (float32, shape [N, A] up to one -1 dimension or a broadcast scalar,
finite and in [-1, 1]: the environments' own check) and steps the batch. Vehicles reset
themselves by the autoreset mode, so the world's state stays RUNNING. **Reset** and
**ResetWorld** take ``seed`` (an integer, or one unsigned integer per vehicle) and
``reset_mask`` (bool [N]: reset only those, the others keep their episodes).

**Ownership and limits.** A world belongs to the connection (the ``Process`` stream) that
created it, and is destroyed when that connection ends, whether it left cleanly or not; a
world or connection idle longer than ``idle_timeout_s`` is dropped too. Any connection may
join a world by its name, which is random and unguessable, but only one at a time; only its
owner destroys it, and only its owner or the connection joined to it resets it. The
server caps the concurrent connections, the worlds, the vehicles per world and the message
size (:class:`Limits`).

**Errors** come back as the protocol's error status on the stream (``INVALID_ARGUMENT``,
``NOT_FOUND``, ``FAILED_PRECONDITION``, ``RESOURCE_EXHAUSTED``, ``UNIMPLEMENTED``), with a
message that names the field, and the stream goes on; nothing one client sends reaches
another's world.

**Security.** :func:`serve` binds the loopback unless ``allow_remote`` is set. Off the
loopback it requires TLS (a certificate and key: gRPC's server credentials) and a token,
which every RPC must carry as ``authorization: Bearer <token>`` metadata and which is
compared in constant time. The server trusts an authenticated client with CPU time and
memory up to the limits, and nothing more: it reads no files a client names, runs no code
a client sends (settings are typed tensors, never pickles), and its worlds are isolated.

Needs the ``server`` extra (``pip install -e .[server]``: dm-env-rpc and grpcio).
"""

from __future__ import annotations

import hmac
import ipaddress
import itertools
import logging
import secrets
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from concurrent import futures
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import grpc
import numpy as np
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb
from dm_env_rpc.v1 import dm_env_rpc_pb2_grpc
from google.rpc import code_pb2, status_pb2

from ..envs.checks import autoreset_mode
from ..envs.config import EnvConfig
from ..envs.flapmav import FlapMavVectorEnv
from ..envs.registry import env_id_of, task_of
from . import wire

#: The task of a CreateWorld that names none: the environments' default (the core's).
DEFAULT_TASK = env_id_of(EnvConfig().task)

log = logging.getLogger("flapmav.server")

DEFAULT_ADDRESS = "127.0.0.1:50051"
#: Environment arguments a client may not set (see the module docs).
RESERVED = ("render_mode", "threads", "copy", "gains")


@dataclass(frozen=True)
class Limits:
    """What one server gives its clients at most."""

    max_connections: int = 16
    """Concurrent connections (``Process`` streams); one more is refused with RESOURCE_EXHAUSTED."""
    max_worlds: int = 64
    """Worlds alive at once, over all connections."""
    max_vehicles: int = 4096
    """Vehicles per world."""
    max_message_bytes: int = 16 * 2**20
    """Largest request or response, in bytes (gRPC's message limits; a world whose
    responses could exceed it is refused)."""
    idle_timeout_s: float = 300.0
    """A connection that sends nothing for this long is closed, and its worlds destroyed."""

    def __post_init__(self) -> None:
        for name in ("max_connections", "max_worlds", "max_vehicles", "max_message_bytes"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} = {value!r} is outside the allowed range: whole numbers >= 1")
        if not self.idle_timeout_s > 0:
            raise ValueError(f"idle_timeout_s = {self.idle_timeout_s!r} is outside the allowed range (0, inf)")


class RequestError(Exception):
    """A request the server refuses: a google.rpc code and a message naming the field."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


def _invalid(message: str) -> RequestError:
    return RequestError(code_pb2.INVALID_ARGUMENT, message)


def _show(value: Any) -> str:
    """A value for an error message: its repr on one line, cut at 80 characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= 80 else text[:77] + "..."


def _unpack(name: str, tensor: pb.Tensor) -> Any:
    """A setting's tensor as NumPy (:func:`wire.unpack`); a tensor that does not decode (a
    shape that does not fit its payload, a broadcast too large) is refused by name."""
    try:
        return wire.unpack(tensor)
    except (ValueError, TypeError) as err:
        raise _invalid(f"setting {name!r} with shape {list(tensor.shape)}: {err}") from None


def _scalar(name: str, tensor: pb.Tensor, kind: type) -> Any:
    value = _unpack(name, tensor)
    if np.ndim(value) != 0:
        raise _invalid(f"setting {name!r} must be a scalar, got shape {list(tensor.shape)}")
    value = value.item() if isinstance(value, np.generic) else value
    ok = isinstance(value, kind) and not (kind is int and isinstance(value, bool))
    if not ok:
        raise _invalid(f"setting {name!r} = {_show(value)} must be a {kind.__name__}")
    return value


def _python(name: str, tensor: pb.Tensor) -> Any:
    """An environment argument's value: a Python scalar, or a list for a 1-D tensor."""
    value = _unpack(name, tensor)
    if isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise _invalid(f"setting {name!r} must be a scalar or 1-D, got shape {list(value.shape)}")
        return value.tolist()
    return value.item() if isinstance(value, np.generic) else value


def _seeds(settings: Mapping[str, pb.Tensor], num_envs: int) -> Any:
    """A ``seed`` setting: None, an int (vehicle i gets seed + i) or one per vehicle."""
    if "seed" not in settings:
        return None
    value = _unpack("seed", settings["seed"])
    if np.ndim(value) == 0:
        if (
            not isinstance(value, (int, np.integer))
            or isinstance(value, (bool, np.bool_))
            or not 0 <= int(value) <= 2**64 - num_envs
        ):
            # vehicle i gets seed + i: the last one's must fit 64 bits too
            raise _invalid(
                f"setting 'seed' = {_show(value)} is outside the allowed range: whole numbers in [0, 2**64 - num_envs] = [0, {2**64 - num_envs}]"
            )
        return int(value)
    if value.shape != (num_envs,) or value.dtype.kind not in "iu" or (value < 0).any():
        raise _invalid(
            f"setting 'seed' must be a whole number or {num_envs} whole numbers >= 0 (one per vehicle), got {value.dtype} {list(value.shape)}"
        )
    return [int(s) for s in value.tolist()]


def _reset_mask(settings: Mapping[str, pb.Tensor], num_envs: int) -> np.ndarray | None:
    if "reset_mask" not in settings:
        return None
    mask = np.asarray(_unpack("reset_mask", settings["reset_mask"]))
    if mask.dtype != np.bool_ or mask.shape != (num_envs,):
        raise _invalid(f"setting 'reset_mask' must be bool [{num_envs}], got {mask.dtype} {list(mask.shape)}")
    return mask


class World:
    """One batch of vehicles on the server, and who may step it."""

    def __init__(self, name: str, env: FlapMavVectorEnv, owner: int):
        self.name, self.env, self.owner = name, env, owner
        self.lock = threading.Lock()
        self.joined_by: int | None = None
        self.starting = True  # the next step starts a sequence
        self.action_shape = (env.num_envs, env.action_dim)
        self.specs = wire.specs(env.num_envs, env.obs_dim, env.action_dim)
        self.destroyed = False

    def reset(self, settings: Mapping[str, pb.Tensor]) -> None:
        unknown = set(settings) - {"seed", "reset_mask"}
        if unknown:
            raise _invalid(f"unknown reset setting(s) {sorted(unknown)}: allowed are 'seed' and 'reset_mask'")
        n = self.env.num_envs
        seed, mask = _seeds(settings, n), _reset_mask(settings, n)
        try:
            self.env.reset(seed=seed, options=None if mask is None else {"reset_mask": mask})
        except ValueError as err:
            raise _invalid(f"setting 'seed': {err}") from None
        self.starting = True

    def step(self, request: pb.StepRequest, out: pb.StepResponse) -> None:
        """Steps the world (or starts its sequence) into ``out``."""
        uids = list(dict.fromkeys(request.requested_observations))  # duplicates are redundant
        for uid in uids:
            if not 1 <= uid <= len(wire.OBSERVATION_NAMES):
                raise _invalid(f"requested observation uid {uid} is not one of 1..{len(wire.OBSERVATION_NAMES)}")
        env = self.env
        if self.starting:
            self.starting = False  # actions ignored: the observations of the reset
            env.buffers.start()
        else:
            env.step_arrays(self._action(request.actions))
        out.state = pb.EnvironmentStateType.RUNNING
        for uid in uids:
            self._observation(uid, out.observations[uid])  # packed in place, not copied

    def _action(self, actions: Mapping[int, pb.Tensor]) -> np.ndarray:
        unknown = set(actions) - {wire.ACTION_UID}
        if unknown:
            raise _invalid(
                f"action uid(s) {sorted(unknown)} unknown: the only action is uid {wire.ACTION_UID} ({wire.ACTION_NAME!r})"
            )
        if wire.ACTION_UID not in actions:
            raise _invalid(
                f"the step has no action: uid {wire.ACTION_UID} ({wire.ACTION_NAME!r}), float32 {list(self.action_shape)}"
            )
        tensor = actions[wire.ACTION_UID]
        payload = tensor.WhichOneof("payload")
        if payload != "floats":
            raise _invalid(f"action {wire.ACTION_NAME!r} must be float32 ('floats'), got {payload!r}")
        shape = list(tensor.shape)
        if shape.count(-1) > 1:
            raise _invalid(f"action {wire.ACTION_NAME!r} has shape {shape}: at most one dimension may be -1")
        try:
            value = np.asarray(wire.unpack(tensor), dtype=np.float32)
        except ValueError as err:
            raise _invalid(f"action {wire.ACTION_NAME!r} with shape {shape}: {err}") from None
        if value.shape != self.action_shape:
            raise _invalid(
                f"action {wire.ACTION_NAME!r} has shape {list(value.shape)}, expected {list(self.action_shape)}"
            )
        return value

    def _observation(self, uid: int, out: pb.Tensor) -> None:
        buffers, name = self.env.buffers, wire.OBSERVATION_NAMES[uid - 1]
        value: np.ndarray
        if name in wire.BUFFER_OF:
            value = getattr(buffers, wire.BUFFER_OF[name])
        elif name == "discount":
            value = np.where(buffers.terminated, 0.0, 1.0)
        else:
            value = buffers.column(name.removeprefix("info."))
        wire.pack(value, out)


@dataclass
class Connection:
    """One client's stream: the worlds it created and the one it has joined."""

    id: int
    context: Any
    peer: str
    last_seen: float = field(default_factory=time.monotonic)
    joined: World | None = None
    worlds: set[str] = field(default_factory=set)


class Servicer(dm_env_rpc_pb2_grpc.EnvironmentServicer):
    """dm_env_rpc's ``Environment`` service over flapmav worlds (see the module docs)."""

    def __init__(self, limits: Limits = Limits(), world_threads: int = 1):
        self.limits = limits
        self.world_threads = world_threads
        self._lock = threading.Lock()
        self._worlds: dict[str, World] = {}
        self._connections: dict[int, Connection] = {}
        self._ids = itertools.count(1)

    # The stream: one per connection.
    def Process(
        self, request_iterator: Iterator[pb.EnvironmentRequest], context: Any
    ) -> Iterator[pb.EnvironmentResponse]:
        conn = Connection(next(self._ids), context, context.peer())
        with self._lock:
            full = len(self._connections) >= self.limits.max_connections
            if not full:
                self._connections[conn.id] = conn
        if full:
            context.abort(
                grpc.StatusCode.RESOURCE_EXHAUSTED,
                f"the server takes at most max_connections = {self.limits.max_connections} connections at once",
            )
        try:
            for request in request_iterator:
                conn.last_seen = time.monotonic()
                yield self.respond(conn, request)
                conn.last_seen = time.monotonic()
        finally:
            self._disconnect(conn)

    def respond(self, conn: Connection, request: pb.EnvironmentRequest) -> pb.EnvironmentResponse:
        """The response to one request of ``conn``: its payload, or the error status."""
        kind = request.WhichOneof("payload")
        try:
            handler = getattr(self, f"_{kind}", None)
            if handler is None:
                raise RequestError(code_pb2.UNIMPLEMENTED, f"request {kind!r} is not supported (no extensions)")
            response = pb.EnvironmentResponse()
            getattr(response, kind).SetInParent()
            handler(conn, getattr(request, kind), getattr(response, kind))  # fills it in place
            return response
        except RequestError as err:
            return pb.EnvironmentResponse(error=status_pb2.Status(code=err.code, message=str(err)))
        except Exception as err:  # never lose the stream to one request; log what went wrong
            log.exception("connection %d: %s failed", conn.id, kind)
            return pb.EnvironmentResponse(
                error=status_pb2.Status(code=code_pb2.INTERNAL, message=f"{kind}: {type(err).__name__}: {err}")
            )

    def _world(self, name: str) -> World:
        world = self._worlds.get(name)  # None: still being created
        if world is None:
            raise RequestError(code_pb2.NOT_FOUND, f"world_name = {name!r}: no such world")
        return world

    def _joined(self, conn: Connection, what: str) -> World:
        world = conn.joined
        if world is None:
            raise RequestError(code_pb2.FAILED_PRECONDITION, f"{what} before JoinWorld: join a world first")
        if world.destroyed:
            conn.joined = None
            raise RequestError(
                code_pb2.NOT_FOUND, f"world {world.name!r} was destroyed (its connection ended or idled out)"
            )
        return world

    def _create_world(self, conn: Connection, request: pb.CreateWorldRequest, out: pb.CreateWorldResponse) -> None:
        settings = dict(request.settings)
        env_id = _scalar("task", settings.pop("task"), str) if "task" in settings else DEFAULT_TASK
        try:
            task = task_of(env_id)
        except ValueError as err:
            raise _invalid(f"setting 'task': {err}") from None
        num_envs = _scalar("num_envs", settings.pop("num_envs"), int) if "num_envs" in settings else 1
        limits = self.limits
        if not 1 <= num_envs <= limits.max_vehicles:
            raise _invalid(
                f"setting 'num_envs' = {num_envs} is outside the allowed range [1, {limits.max_vehicles}] (max_vehicles)"
            )
        seed = _seeds(settings, num_envs)
        settings.pop("seed", None)
        mode_name = (
            _scalar("autoreset_mode", settings.pop("autoreset_mode"), str)
            if "autoreset_mode" in settings
            else "next_step"
        )
        try:
            mode = autoreset_mode(mode_name)
        except ValueError as err:
            raise _invalid(f"setting {err}") from None
        kwargs: dict[str, Any] = {}
        params: dict[str, Any] = {}
        for name, tensor in settings.items():
            if name in RESERVED:
                raise _invalid(f"setting {name!r} cannot be set by a client (reserved: {', '.join(RESERVED)})")
            if name.startswith("params."):
                params[name.removeprefix("params.")] = _python(name, tensor)
            else:
                kwargs[name] = _python(name, tensor)
        with self._lock:
            if len(self._worlds) >= limits.max_worlds:
                raise RequestError(
                    code_pb2.RESOURCE_EXHAUSTED, f"the server holds max_worlds = {limits.max_worlds} worlds already"
                )
            name = f"world-{secrets.token_hex(8)}"
            self._worlds[name] = None  # type: ignore[assignment]  # reserved while it is built
        try:
            try:
                env = FlapMavVectorEnv(
                    task, num_envs, autoreset_mode=mode, threads=self.world_threads, params=params or None, **kwargs
                )
            except (ValueError, TypeError) as err:
                raise _invalid(f"setting: {err}") from None
            if (size := wire.response_bytes(num_envs, env.obs_dim)) > limits.max_message_bytes:
                raise RequestError(
                    code_pb2.RESOURCE_EXHAUSTED,
                    f"setting 'num_envs' = {num_envs}: a step's response could take {size} bytes, over max_message_bytes = {limits.max_message_bytes}",
                )
            env.reset(seed=seed)
        except BaseException:
            with self._lock:
                del self._worlds[name]
            raise
        world = World(name, env, conn.id)
        with self._lock:
            self._worlds[name] = world
            conn.worlds.add(name)
        log.info(
            "created world %s: %s, %d vehicles, for connection %d (%s)", name, env_id, num_envs, conn.id, conn.peer
        )
        out.world_name = name

    def _join_world(self, conn: Connection, request: pb.JoinWorldRequest, out: pb.JoinWorldResponse) -> None:
        if request.settings:
            raise _invalid(f"JoinWorld takes no settings, got {sorted(request.settings)}")
        if conn.joined is not None and not conn.joined.destroyed:
            raise RequestError(
                code_pb2.FAILED_PRECONDITION,
                f"this connection has joined world {conn.joined.name!r} already: leave it first",
            )
        with self._lock:
            world = self._world(request.world_name)
            if world.joined_by is not None:
                raise RequestError(
                    code_pb2.FAILED_PRECONDITION, f"world_name = {request.world_name!r} is joined by another connection"
                )
            world.joined_by = conn.id
        conn.joined = world
        world.starting = True
        out.specs.CopyFrom(world.specs)

    def _leave_world(
        self, conn: Connection, request: pb.LeaveWorldRequest | None = None, out: pb.LeaveWorldResponse | None = None
    ) -> None:
        world, conn.joined = conn.joined, None
        if world is not None:
            with self._lock:
                world.joined_by = None

    def _step(self, conn: Connection, request: pb.StepRequest, out: pb.StepResponse) -> None:
        world = self._joined(conn, "Step")
        with world.lock:
            try:
                world.step(request, out)
            except ValueError as err:  # the environments' own checks (of the actions, of an ended episode)
                raise _invalid(str(err)) from None

    def _reset(self, conn: Connection, request: pb.ResetRequest, out: pb.ResetResponse) -> None:
        world = self._joined(conn, "Reset")
        with world.lock:
            world.reset(request.settings)
        out.specs.CopyFrom(world.specs)

    def _reset_world(self, conn: Connection, request: pb.ResetWorldRequest, out: pb.ResetWorldResponse) -> None:
        with self._lock:
            world = self._world(request.world_name)
            if conn.id not in (world.owner, world.joined_by):
                raise RequestError(
                    code_pb2.PERMISSION_DENIED, f"world_name = {request.world_name!r} belongs to another connection"
                )
        with world.lock:
            world.reset(request.settings)

    def _destroy_world(self, conn: Connection, request: pb.DestroyWorldRequest, out: pb.DestroyWorldResponse) -> None:
        with self._lock:
            world = self._world(request.world_name)
            if world.owner != conn.id:
                raise RequestError(
                    code_pb2.PERMISSION_DENIED, f"world_name = {request.world_name!r} belongs to another connection"
                )
            if world.joined_by is not None and world.joined_by != conn.id:
                raise RequestError(
                    code_pb2.FAILED_PRECONDITION, f"world_name = {request.world_name!r} is joined by another connection"
                )
        if conn.joined is world:
            self._leave_world(conn)
        self._drop(world, "destroyed by its connection")

    def _drop(self, world: World, why: str) -> None:
        with self._lock:
            if self._worlds.get(world.name) is not world:
                return
            del self._worlds[world.name]
            owner = self._connections.get(world.owner)
            if owner is not None:
                owner.worlds.discard(world.name)
        with world.lock:
            world.destroyed = True
            world.env.close()
        log.info("destroyed world %s (%s)", world.name, why)

    @contextmanager
    def in_process(self, peer: str = "in process") -> Iterator[Connection]:
        """A connection that calls :meth:`respond` in this process, with no gRPC (for the
        benchmark of the servicer's own time); its worlds are destroyed when it ends."""
        conn = Connection(next(self._ids), None, peer)
        try:
            yield conn
        finally:
            self._disconnect(conn)

    def world(self, name: str) -> World | None:
        """The world called ``name``, or None."""
        with self._lock:
            return self._worlds.get(name)

    def _disconnect(self, conn: Connection, why: str = "its connection ended") -> None:
        self._leave_world(conn)
        with self._lock:
            self._connections.pop(conn.id, None)
            worlds = [self._worlds[name] for name in conn.worlds if self._worlds.get(name) is not None]
        for world in worlds:
            self._drop(world, why)

    def reap_idle(self, now: float | None = None) -> int:
        """Closes the connections idle past ``idle_timeout_s`` (their worlds go with them);
        returns how many. :func:`serve` calls it about every second."""
        now = time.monotonic() if now is None else now
        with self._lock:
            idle = [c for c in self._connections.values() if now - c.last_seen > self.limits.idle_timeout_s]
        for conn in idle:
            log.info("connection %d (%s) idle for over %g s: closed", conn.id, conn.peer, self.limits.idle_timeout_s)
            self._disconnect(conn, f"its connection idled for over {self.limits.idle_timeout_s:g} s")
            conn.context.cancel()
        return len(idle)

    @property
    def world_count(self) -> int:
        with self._lock:
            return sum(w is not None for w in self._worlds.values())

    @property
    def connection_count(self) -> int:
        with self._lock:
            return len(self._connections)


class _TokenCheck(grpc.ServerInterceptor):
    """Refuses every RPC whose ``authorization`` metadata is not ``Bearer <token>``."""

    def __init__(self, token: str):
        self._expected = f"Bearer {token}".encode()

        def refuse(request: Any, context: Any) -> None:
            context.abort(
                grpc.StatusCode.UNAUTHENTICATED, "missing or wrong token: send 'authorization: Bearer <token>' metadata"
            )

        self._refusal = grpc.stream_stream_rpc_method_handler(lambda it, ctx: refuse(it, ctx))

    def intercept_service(self, continuation: Any, handler_call_details: Any) -> Any:
        given = dict(handler_call_details.invocation_metadata or ()).get("authorization", "")
        if hmac.compare_digest(given.encode(), self._expected):
            return continuation(handler_call_details)
        return self._refusal


def is_loopback(address: str) -> bool:
    """Whether ``host:port`` (``[v6]:port`` for IPv6) names the loopback."""
    host = address.rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Security:
    """TLS and the token (see the module docs). ``tls``: the PEM files of the certificate
    (chain) and its private key."""

    tls_cert: Path | None = None
    tls_key: Path | None = None
    token: str | None = None

    def __post_init__(self) -> None:
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("TLS needs both tls_cert and tls_key")
        if self.token is not None and len(self.token) < 16:
            raise ValueError(f"token has {len(self.token)} characters: at least 16 are needed")


class Server:
    """A running server (:func:`serve`): its ``address`` (with the port it bound) and
    ``servicer``; :meth:`stop` shuts it down, destroying every world."""

    def __init__(self, grpc_server: Any, servicer: Servicer, address: str, secure: bool):
        self._server, self.servicer, self.address, self.secure = grpc_server, servicer, address, secure
        self._stopped = threading.Event()
        self._reaper = threading.Thread(target=self._reap, name="flapmav-reaper", daemon=True)
        self._reaper.start()

    def _reap(self) -> None:
        period = min(1.0, self.servicer.limits.idle_timeout_s / 4)
        while not self._stopped.wait(period):
            self.servicer.reap_idle()

    def stop(self, grace_s: float = 1.0) -> None:
        """Stops taking requests, ends the streams after ``grace_s`` and destroys every world."""
        self._stopped.set()
        self._server.stop(grace_s).wait()

    def wait(self) -> None:
        """Blocks until the server stops."""
        self._server.wait_for_termination()


def serve(
    address: str = DEFAULT_ADDRESS,
    *,
    limits: Limits = Limits(),
    security: Security = Security(),
    allow_remote: bool = False,
    world_threads: int = 1,
) -> Server:
    """Starts a server on ``address`` (port 0: any free port; the returned server's
    ``address`` says which) and returns it running. An address off the loopback needs
    ``allow_remote`` and then TLS and a token. ``world_threads`` is each world's step
    threads (1: a world steps in its connection's thread, so that worlds step side by side)."""
    if not is_loopback(address):
        if not allow_remote:
            raise ValueError(
                f"address = {address!r} is not the loopback: binding it needs allow_remote (--allow-remote)"
            )
        if security.tls_cert is None or security.token is None:
            raise ValueError(f"address = {address!r} is off the loopback: it needs TLS (tls_cert, tls_key) and a token")
    if world_threads < 0:
        raise ValueError(f"world_threads = {world_threads} is outside the allowed range [0, inf) (0: all cores)")
    servicer = Servicer(limits, world_threads)
    options = [
        ("grpc.max_receive_message_length", limits.max_message_bytes),
        ("grpc.max_send_message_length", limits.max_message_bytes),
        ("grpc.so_reuseport", 0),
    ]
    interceptors = [_TokenCheck(security.token)] if security.token is not None else []
    # One thread per stream, and one more so that a connection over the limit is told so.
    pool = futures.ThreadPoolExecutor(max_workers=limits.max_connections + 1, thread_name_prefix="flapmav-rpc")
    grpc_server = grpc.server(
        pool, options=options, interceptors=interceptors, maximum_concurrent_rpcs=limits.max_connections + 1
    )
    dm_env_rpc_pb2_grpc.add_EnvironmentServicer_to_server(servicer, grpc_server)
    if security.tls_cert is not None and security.tls_key is not None:
        credentials = grpc.ssl_server_credentials([(security.tls_key.read_bytes(), security.tls_cert.read_bytes())])
        port = grpc_server.add_secure_port(address, credentials)
    else:
        port = grpc_server.add_insecure_port(address)
    if port == 0:
        raise OSError(f"could not bind address = {address!r}")
    grpc_server.start()
    host = address.rsplit(":", 1)[0]
    return Server(grpc_server, servicer, f"{host}:{port}", security.tls_cert is not None)


_READY_TIMEOUT_S = 60.0


class ServerProcess:
    """``flapmav serve`` as a subprocess (by default on a free loopback port; ``args``: more
    flags), for benchmarks and tests: ``address`` once it is ready; a context manager that
    stops it (SIGTERM, then SIGKILL) by its id on exit."""

    def __init__(self, *args: str, address: str = "127.0.0.1:0"):
        self.process = subprocess.Popen(
            [sys.executable, "-m", "flapmav_env", "serve", "--address", address, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        self.address = self._ready()

    def _ready(self) -> str:
        assert self.process.stdout is not None
        found: list[str] = []

        def read() -> None:
            line = self.process.stdout.readline() if self.process.stdout else ""
            found.append(line)

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        reader.join(_READY_TIMEOUT_S)
        line = found[0] if found else ""
        if "ready on " not in line:
            self.stop()
            raise RuntimeError(f"flapmav serve did not report ready within {_READY_TIMEOUT_S:g} s (got {line!r})")
        return line.split("ready on ", 1)[1].split()[0]

    def stop(self) -> int:
        """Stops the server; its exit status."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        return self.process.returncode

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()
