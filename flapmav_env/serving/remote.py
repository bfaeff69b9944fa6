"""Gymnasium environments over a flapmav server (``flapmav serve``, :mod:`flapmav_env.serving.server`).

``gymnasium.make("FlapMAV-Remote-v0", address="127.0.0.1:50051", task="FlapMAV-Hover-v4")``
and ``gymnasium.make_vec("FlapMAV-Remote-v0", num_envs=N, vectorization_mode="vector_entry_point",
address=..., task=...)`` fly ``task`` on the server: a world of 1 (or N) vehicles that the
environment creates, joins and destroys on ``close()``. Any other keyword argument is an
argument of ``task``'s environment (``w_energy``, ``duration_s``, ``params`` as a dict of
vehicle fields, ...) and goes to the server as a world setting. On the same seeds and
actions they return what ``FlapMavEnv`` and ``FlapMavVectorEnv`` return in process, bit for
bit (tested): the server steps the same Rust batch, and :class:`RemoteVectorEnv` turns the
arrays it receives into Gymnasium's returns with the same code
(:class:`flapmav_env.envs.ArrayVectorEnv`). The SB3 adapter
(``flapmav_env.envs.sb3.FlapMavVecEnv("FlapMAV-Remote-v0", N, address=..., task=...)``) and RLlib
(a ``register_env`` creator that returns a :class:`RemoteVectorEnv`) train through them.

Every call has a deadline (``timeout_s``): a server that dies or stops answering raises
``ConnectionError`` or ``TimeoutError`` naming the address, never a hang, and the world is
gone with it (make a new environment). A request the server refuses raises ``ValueError``
(a bad argument or action, with the server's message naming it) or ``RuntimeError``.
``token`` (sent as ``authorization: Bearer <token>`` on every call) and
``root_certificates`` (PEM bytes or a path: TLS) reach a server off the loopback.
Seeds must be whole numbers (an int s seeds vehicle i with s + i, as in process) or a
list of them, one per vehicle; rendering is not served.

Needs the ``server`` extra (``pip install -e .[server]``).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import grpc
import gymnasium as gym
import numpy as np
from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb
from dm_env_rpc.v1 import dm_env_rpc_pb2_grpc, message_utils
from dm_env_rpc.v1.error import DmEnvRpcError
from google.rpc import code_pb2
from gymnasium.vector import AutoresetMode

from ..envs import checks
from ..envs.flapmav import ArrayVectorEnv
from ..envs.registry import env_id_of
from . import wire

DEFAULT_ADDRESS = "127.0.0.1:50051"
DEFAULT_TASK = env_id_of("Hover")


class RemoteConnection:
    """A dm_env_rpc connection (``send``, ``close``, as ``dm_env_rpc.v1.connection``'s)
    with a deadline on every call: ``send`` raises ``TimeoutError`` when no answer comes
    within ``timeout_s``, and ``ConnectionError`` when the stream breaks. A server's
    refusal raises dm_env_rpc's ``DmEnvRpcError``, so that its ``dm_env_adaptor`` works
    over it too."""

    def __init__(
        self,
        address: str = DEFAULT_ADDRESS,
        *,
        token: str | None = None,
        root_certificates: bytes | str | Path | None = None,
        timeout_s: float = 30.0,
    ):
        if not timeout_s > 0:
            raise ValueError(f"timeout_s = {timeout_s!r} is outside the allowed range (0, inf)")
        self.address, self.timeout_s = address, timeout_s
        options = [("grpc.max_send_message_length", -1), ("grpc.max_receive_message_length", -1)]
        if root_certificates is not None:
            pem = (
                Path(root_certificates).read_bytes()
                if isinstance(root_certificates, (str, Path))
                else root_certificates
            )
            self._channel = grpc.secure_channel(
                address, grpc.ssl_channel_credentials(root_certificates=pem), options=options
            )
        else:
            self._channel = grpc.insecure_channel(address, options=options)
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout_s)
        except grpc.FutureTimeoutError:
            self._channel.close()
            raise ConnectionError(f"no flapmav server answered at {address} within timeout_s = {timeout_s} s") from None
        metadata = [("authorization", f"Bearer {token}")] if token is not None else None
        self._requests: queue.SimpleQueue[pb.EnvironmentRequest | None] = queue.SimpleQueue()
        self._responses = dm_env_rpc_pb2_grpc.EnvironmentStub(self._channel).Process(
            iter(self._requests.get, None), metadata=metadata
        )
        self._pending_since: float | None = None
        self._timed_out = False
        self._closed = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="flapmav-remote-deadline", daemon=True)
        self._watchdog.start()

    def _watch(self) -> None:
        # Cancels the stream when a call has waited past its deadline; next() then raises.
        period = min(0.25, self.timeout_s / 4)
        while not self._closed.wait(period):
            since = self._pending_since
            if since is not None and time.monotonic() - since > self.timeout_s:
                self._timed_out = True
                self._responses.cancel()
                return

    def send(self, request: Any) -> Any:
        """Sends one request (``CreateWorldRequest``, ``StepRequest``, ...) and returns its response."""
        return self.exchange(*message_utils.pack_environment_request(request))

    def exchange(self, envelope: pb.EnvironmentRequest, field_name: str) -> Any:
        """Sends a request already in its envelope (``field_name``: its payload's name) and
        returns the response's payload."""
        if self._closed.is_set():
            raise ConnectionError(f"the connection to {self.address} is closed")
        self._pending_since = time.monotonic()
        try:
            self._requests.put(envelope)
            response = next(self._responses)
        except (grpc.RpcError, StopIteration) as err:
            self._closed.set()
            if self._timed_out:
                raise TimeoutError(
                    f"the flapmav server at {self.address} did not answer within timeout_s = {self.timeout_s} s"
                ) from None
            detail = err.details() if isinstance(err, grpc.RpcError) else "the stream ended"
            code = err.code().name if isinstance(err, grpc.RpcError) else "CLOSED"
            raise ConnectionError(
                f"lost the flapmav server at {self.address} ({code}: {detail}); its worlds are gone"
            ) from None
        finally:
            self._pending_since = None
        return message_utils.unpack_environment_response(response, field_name)

    def close(self) -> None:
        """Ends the stream (the server then destroys the worlds this connection created)."""
        if not self._closed.is_set():
            self._closed.set()
            self._requests.put(None)
        self._channel.close()

    def __enter__(self) -> RemoteConnection:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _python_error(err: DmEnvRpcError) -> Exception:
    """A server's refusal as the exception the in-process environment would raise."""
    if err.code == code_pb2.INVALID_ARGUMENT:
        return ValueError(err.message)
    return RuntimeError(f"{code_pb2.Code.Name(err.code)}: {err.message}")


def world_settings(task: str, num_envs: int, autoreset_mode: str, config: Mapping[str, Any]) -> dict[str, pb.Tensor]:
    """The CreateWorld settings of an environment's arguments (``params`` a dict of vehicle fields)."""
    settings = {
        "task": wire.pack(np.str_(task)),
        "num_envs": wire.pack(np.int64(num_envs)),
        "autoreset_mode": wire.pack(np.str_(autoreset_mode)),
    }
    for name, value in config.items():
        if name == "params":
            if value is None:
                continue
            if not isinstance(value, Mapping):
                raise ValueError(
                    f"params = {value!r}: a remote environment takes the vehicle as a dict of Params fields"
                )
            settings.update({f"params.{key}": wire.pack(np.asarray(v)) for key, v in value.items()})
        elif value is not None:
            settings[name] = wire.pack(np.asarray(value))
    return settings


def _seed_setting(seeds: list[int | None]) -> dict[str, pb.Tensor]:
    if all(s is None for s in seeds):
        return {}
    if any(s is None for s in seeds):
        raise ValueError("a remote environment seeds all its vehicles or none: the seed list holds None")
    return {"seed": wire.pack(np.asarray(seeds, dtype=np.uint64))}


class RemoteVectorEnv(ArrayVectorEnv):
    """N vehicles of ``task`` stepped on a flapmav server (see the module docs)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        address: str = DEFAULT_ADDRESS,
        task: str = DEFAULT_TASK,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        token: str | None = None,
        root_certificates: bytes | str | Path | None = None,
        timeout_s: float = 30.0,
        **config: Any,
    ):
        self.address, self.task = address, task
        self._world: str | None = None
        self._connection: RemoteConnection | None = None  # so that close() works on a half-made env
        self._connection = RemoteConnection(
            address, token=token, root_certificates=root_certificates, timeout_s=timeout_s
        )
        try:
            self._world = self._send(
                pb.CreateWorldRequest(
                    settings=world_settings(task, num_envs, checks.autoreset_name(autoreset_mode), config)
                )
            ).world_name
            specs = self._send(pb.JoinWorldRequest(world_name=self._world)).specs
        except BaseException:
            self._connection.close()
            raise
        n, action_dim = specs.actions[wire.ACTION_UID].shape
        obs_dim = specs.observations[wire.OBSERVATION_UID["observation"]].shape[1]
        self.init_buffers(n, obs_dim, action_dim, autoreset_mode, copy)
        names = ["observation", "reward", "terminated", "truncated", "info_table"]
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            names.append("final_observation")
        self._requested = [wire.OBSERVATION_UID[name] for name in names]
        self._targets: dict[int, np.ndarray] = {
            wire.OBSERVATION_UID[name]: getattr(self.buffers, field) for name, field in wire.BUFFER_OF.items()
        }

    def _send(self, request: Any) -> Any:
        assert self._connection is not None
        try:
            return self._connection.send(request)
        except DmEnvRpcError as err:
            raise _python_error(err) from None

    def _exchange(self, envelope: pb.EnvironmentRequest, field_name: str) -> Any:
        assert self._connection is not None
        try:
            return self._connection.exchange(envelope, field_name)
        except DmEnvRpcError as err:
            raise _python_error(err) from None

    def reset_batch(self, seeds: list[int | None], mask: np.ndarray | None) -> None:
        settings = _seed_setting(seeds)
        if mask is not None:
            settings["reset_mask"] = wire.pack(mask)
        self._send(pb.ResetRequest(settings=settings))
        # The step that starts the sequence returns the reset observations.
        response = self._send(pb.StepRequest(requested_observations=[wire.OBSERVATION_UID["observation"]]))
        obs = wire.unpack(response.observations[wire.OBSERVATION_UID["observation"]])
        if mask is None:
            self.buffers.obs[:] = obs
        else:
            self.buffers.obs[mask] = obs[mask]

    def step_batch(self, actions: np.ndarray) -> None:
        envelope = pb.EnvironmentRequest()
        wire.pack(actions, envelope.step.actions[wire.ACTION_UID])  # built in place, not copied
        envelope.step.requested_observations[:] = self._requested
        response = self._exchange(envelope, "step")
        for uid, tensor in response.observations.items():
            self._targets[uid][...] = wire.unpack(tensor)

    def close_extras(self, **kwargs: Any) -> None:
        """Leaves and destroys the world, and closes the connection."""
        if self._connection is None:
            return
        try:
            if self._world is not None:
                self._send(pb.LeaveWorldRequest())
                self._send(pb.DestroyWorldRequest(world_name=self._world))
        except (ConnectionError, TimeoutError, RuntimeError, ValueError):
            pass  # the server is gone, or has dropped the world already
        finally:
            self._world = None
            self._connection.close()


class RemoteEnv(gym.Env[np.ndarray, np.ndarray]):
    """One vehicle of ``task`` on a flapmav server: a world of one (see the module docs)."""

    metadata = {"render_modes": []}

    def __init__(self, address: str = DEFAULT_ADDRESS, task: str = DEFAULT_TASK, **kwargs: Any):
        self._venv = RemoteVectorEnv(address, task, 1, autoreset_mode=AutoresetMode.DISABLED, **kwargs)
        self.address, self.task = address, task
        self.observation_space, self.action_space = checks.spaces(self._venv.obs_dim, self._venv.action_dim)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs, _ = self._venv.reset(seed=None if seed is None else [seed])
        return obs[0], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        b = self._venv.step_arrays(checks.actions(action, (self._venv.action_dim,)).reshape(1, -1))
        return b.obs[0].copy(), float(b.reward[0]), bool(b.terminated[0]), bool(b.truncated[0]), b.step_info(0)

    def close(self) -> None:
        self._venv.close()
