"""The fuzz targets: one per Python entry point of flapmav, each ``target(data: bytes)``.

A target drives the release build with whatever ``data`` makes (a file's bytes, or values
drawn by ``atheris.FuzzedDataProvider``) and returns normally when flapmav behaved: it
returned finite outputs, or refused the input with a clean one-line ``ValueError`` or
``TypeError`` (the project's standard), or, for the server, answered with an error status
other than INTERNAL. Anything else propagates: another exception, PyO3's
``PanicException`` (a ``BaseException``, so never caught here), a NaN or inf in an output,
a response that is not a valid dm_env_rpc message. :data:`TARGETS` maps their names to them.

The targets need no network: the server target drives :class:`flapmav_env.serving.server.Servicer`
in process. Files a target writes go to one temporary folder per process.
"""

from __future__ import annotations

import atexit
import contextlib
import math
import shutil
import struct
import tempfile
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import atheris
import numpy as np
from gymnasium.vector import AutoresetMode

import flapmav_env  # noqa: F401  (registers the environments)
from flapmav_env import _core
from flapmav_env.envs import TASKS, FlapMavVectorEnv, env_id_of, task_of
from flapmav_env.envs.config import EnvConfig, FlightConfig, Params, env_config
from flapmav_env.learn.config import train_config


class Crash(AssertionError):
    """What a target raises for a wrong outcome that is not an exception of flapmav's own
    (a non-finite output, an invalid response, a messy error message)."""


# ---------------------------------------------------------------------------------------------
# Shared helpers

_TMP: Path | None = None


def _tmp() -> Path:
    global _TMP
    if _TMP is None:
        _TMP = Path(tempfile.mkdtemp(prefix="flapmav-fuzz-"))
        atexit.register(shutil.rmtree, _TMP, True)
    return _TMP


def _file(name: str, data: bytes) -> Path:
    path = _tmp() / name
    path.write_bytes(data)
    return path


def _check_message(err: BaseException) -> None:
    """The project's standard: a clean refusal says why in one non-empty line."""
    message = str(err)
    if not message.strip() or "\n" in message.strip():
        raise Crash(f"{type(err).__name__} without a one-line message: {message!r}") from err


@contextlib.contextmanager
def refused_cleanly() -> Iterator[None]:
    """Swallows a clean ``ValueError``/``TypeError`` (checking its message); anything else goes on."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # DeprecationWarnings of renamed settings are fine
            yield
    except (ValueError, TypeError) as err:
        _check_message(err)


def finite(name: str, value: Any) -> None:
    """Raises :class:`Crash` if ``value`` (a number, an array, a dict or list of them) holds a NaN or inf."""
    if isinstance(value, dict):
        for k, v in value.items():
            finite(f"{name}[{k!r}]", v)
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            finite(f"{name}[{i}]", v)
        return
    if isinstance(value, (bool, np.bool_, str, type(None))):
        return
    array = np.asarray(value)
    if array.dtype.kind in "fc" and not np.isfinite(array).all():
        raise Crash(f"{name} is not finite: {value!r}")


def _float(fdp: atheris.FuzzedDataProvider) -> float:
    """Any double, weighted towards the edges: NaN, +-inf, subnormals, 0, -0, huge, and
    values near the defaults' scale."""
    kind = fdp.ConsumeIntInRange(0, 9)
    if kind == 0:
        return fdp.PickValueInList(
            [
                math.nan,
                math.inf,
                -math.inf,
                0.0,
                -0.0,
                5e-324,
                -5e-324,
                2.2250738585072014e-308,
                1.7976931348623157e308,
                -1.7976931348623157e308,
            ]
        )
    if kind == 1:
        return struct.unpack("<d", fdp.ConsumeBytes(8).ljust(8, b"\0"))[0]  # any bit pattern
    if kind <= 4:
        return fdp.ConsumeFloatInRange(-2.0, 2.0)
    if kind <= 6:
        return fdp.ConsumeFloatInRange(0.0, 1.0) * 10.0 ** fdp.ConsumeIntInRange(-12, 4)
    return fdp.ConsumeFloat()


def _params_overrides(fdp: atheris.FuzzedDataProvider, fields: int) -> dict[str, Any]:
    """Overrides of a few Params fields: any float for the float fields, small whole numbers
    (or odd values) for the integer ones, a name or junk for ``airflow``."""
    table = Params.fields()
    out: dict[str, Any] = {}
    for _ in range(fdp.ConsumeIntInRange(0, fields)):
        name = fdp.PickValueInList(table)["name"]
        if name == "substeps_per_cycle":  # bounded: the cost of a cycle grows with it
            out[name] = fdp.PickValueInList([8, 9, 16, 70, 7, 0, -1, 2**64, 2.5, "70", True])
        elif name == "warmup_cycles":
            out[name] = fdp.PickValueInList([0, 1, 5, -1, 2**63, 1.5, None])
        elif name == "airflow":
            out[name] = fdp.PickValueInList(["hover", "relative", "", "HOVER", 1.0])
        else:
            out[name] = _float(fdp)
    return out


def _make_params(fdp: atheris.FuzzedDataProvider, fields: int = 6) -> Params | None:
    overrides = _params_overrides(fdp, fields)
    try:
        return Params(**overrides)
    except (ValueError, TypeError) as err:
        _check_message(err)
        return None


# ---------------------------------------------------------------------------------------------
# Configs


def config_toml(data: bytes) -> None:
    """The TOML configs: a vehicle (``Params.from_file``), a flight config
    (``FlightConfig.from_file``) and a PPO training config (``train_config``), whose
    ``env_id``, ``[env]`` and ``[env.params]`` then build an environment, as
    ``training/train_ppo.py`` does (with one vehicle, stepped once)."""
    path = _file("config.toml", data)
    with refused_cleanly():
        finite("Params.from_file", Params.from_file(path).to_dict())
    with refused_cleanly():
        finite("FlightConfig.from_file", FlightConfig.from_file(path).to_dict())
    with refused_cleanly():
        cfg = train_config(path)
        env_kwargs = cfg["env"]
        if not isinstance(env_kwargs, dict):
            raise TypeError(f"env = {env_kwargs!r} must be a table")
        env = FlapMavVectorEnv(
            task_of(cfg["env_id"]), 1, **{k: v for k, v in env_kwargs.items() if k not in ("render_mode", "threads")}
        )
        _step_once(env)


def _step_once(env: FlapMavVectorEnv) -> None:
    obs, _ = env.reset(seed=0)
    finite("reset's observation", obs)
    obs, reward, _, _, info = env.step(np.zeros((env.num_envs, env.action_dim), dtype=np.float32))
    finite("step's observation", obs)
    finite("step's reward", reward)
    finite("step's info", info)
    env.close()


def config_json(data: bytes) -> None:
    """The JSON configs: ``Params.from_file`` of a ``.json`` file, and a JSON object as the
    keyword settings of ``Params``, ``env_config`` (an environment's settings, as a training
    config's ``[env]`` table gives them) and ``FlightConfig`` (its sections)."""
    import json

    path = _file("config.json", data)
    with refused_cleanly():
        finite("Params.from_file", Params.from_file(path).to_dict())
    try:
        doc = json.loads(data)
    except (ValueError, RecursionError):
        return
    if not isinstance(doc, dict):
        return
    with refused_cleanly():
        finite("Params(**json)", Params(**doc).to_dict())
    with refused_cleanly():
        finite("env_config(**json)", env_config(**doc).to_dict())
    with refused_cleanly():
        finite("FlightConfig(**json)", FlightConfig(**doc).to_dict())
    with refused_cleanly():
        settings = {k: v for k, v in doc.items() if k not in ("render_mode", "threads", "num_envs", "cycles_per_step")}
        _step_once(FlapMavVectorEnv(num_envs=1, **settings))


# ---------------------------------------------------------------------------------------------
# Waypoints

_TIMES = np.array([0.0, 0.01, 0.5, 1.0, 2.0, 5.0, 1e3, -1.0])


def waypoints(data: bytes) -> None:
    """A waypoint file, as ``flapmav fly --maneuver FILE`` reads it: TOML (``[[waypoint]]``
    tables of t, x, z and optional y) or CSV (a header naming t, x, z), by the first byte;
    its reference over a grid of times, and a 3-cycle flight with each baseline."""
    if not data:
        return
    ext = "toml" if data[0] % 2 == 0 else "csv"
    path = _file(f"path.{ext}", data[1:])
    with refused_cleanly():
        reference, duration = _core.maneuver_reference(str(path), _TIMES)
        finite("maneuver_reference", reference)
        finite("maneuver duration", duration)
        if not duration > 0:
            raise Crash(f"maneuver duration = {duration!r} is not positive")
        for controller in ("mim", "scfm"):
            _, summary, _ = _core.fly(controller, str(path), duration_s=0.06, params=None, flight=None, record=False)
            finite(f"fly({controller}) summary", summary)


# ---------------------------------------------------------------------------------------------
# The stroke-averaged model


def _opt(fdp: atheris.FuzzedDataProvider) -> float | None:
    return None if fdp.ConsumeBool() else _float(fdp)


def stroke_average(data: bytes) -> None:
    """``_core.stroke_average`` and ``stroke_average_batch`` on any floats: the commands, the
    stroke's overrides and a vehicle with a few fields of any value."""
    fdp = atheris.FuzzedDataProvider(data)
    params = _make_params(fdp) if fdp.ConsumeBool() else None
    krot, psi0 = _float(fdp), _opt(fdp)
    kw = {"bias": _opt(fdp), "amplitude": _opt(fdp), "omega": _opt(fdp), "split": _opt(fdp), "params": params}
    with refused_cleanly():
        out = _core.stroke_average(krot, psi0, **kw)
        finite("stroke_average", {c["name"]: getattr(out, c["name"]) for c in out.COLUMNS})
    n = fdp.ConsumeIntInRange(0, 6)
    ks = np.array([_float(fdp) for _ in range(n)])
    ps = np.array([_float(fdp) for _ in range(fdp.PickValueInList([n, n, n, n + 1, max(n - 1, 0)]))])
    odd = fdp.ConsumeIntInRange(0, 7)
    if odd == 1:
        with np.errstate(all="ignore"):
            ks = ks.astype(np.float32)
    elif odd == 2:
        ks = ks.reshape(-1, 1) if n else ks
    elif odd == 3:
        ks = ks.tolist()  # type: ignore[assignment]
    with refused_cleanly():
        batch = _core.stroke_average_batch(ks, ps, threads=fdp.PickValueInList([0, 1, 2]), **kw)
        finite("stroke_average_batch", batch)


def trim(data: bytes) -> None:
    """``_core.trim`` and ``hover_start`` of a vehicle with a few fields of any value."""
    fdp = atheris.FuzzedDataProvider(data)
    params = _make_params(fdp, fields=8)
    if params is None and fdp.ConsumeBool():
        return
    with refused_cleanly():
        out = _core.trim(params)
        finite("trim", {c["name"]: getattr(out, c["name"]) for c in out.COLUMNS})
    with refused_cleanly():
        finite("hover_start", _core.hover_start(params))


# ---------------------------------------------------------------------------------------------
# The vector environment

_DTYPES = [np.float32, np.float64, np.float16, np.int64, np.int8, np.uint8, np.bool_, np.complex64, object]
_ENV_SETTINGS = [f["name"] for f in EnvConfig.fields() if f["name"] not in ("task", "cycles_per_step", "duration_s")]


def _seed_value(fdp: atheris.FuzzedDataProvider) -> Any:
    return fdp.PickValueInList(
        [None, 0, 1, -1, 2**32, 2**63, 2**64, -(2**63), 7.5, "3", True, np.int64(5), np.uint64(2**63)]
    )


def _array(fdp: atheris.FuzzedDataProvider, shape_hint: tuple[int, ...]) -> Any:
    """An array of a random dtype and shape (the hint, a neighbour of it, or odd), filled
    with any floats; or a list, a scalar or None."""
    kind = fdp.ConsumeIntInRange(0, 9)
    if kind == 0:
        return fdp.PickValueInList([None, 0.0, math.nan, "a", [], [[1.0]], {}])
    if kind <= 5:
        shape = shape_hint
    elif kind <= 7:
        shape = tuple(max(0, s + fdp.ConsumeIntInRange(-1, 1)) for s in shape_hint)
    else:
        shape = tuple(fdp.ConsumeIntInRange(0, 6) for _ in range(fdp.ConsumeIntInRange(0, 3)))
    size = int(np.prod(shape))
    values = np.array([_float(fdp) for _ in range(size)], dtype=np.float64).reshape(shape)
    dtype = fdp.PickValueInList(_DTYPES) if fdp.ConsumeIntInRange(0, 3) == 0 else np.float32
    with np.errstate(all="ignore"):
        if dtype is object:
            return values.astype(object)
        if np.dtype(dtype).kind in "iub":
            return np.nan_to_num(values).clip(-100, 100).astype(dtype)
        out = values.astype(dtype)
    if fdp.ConsumeIntInRange(0, 5) == 0 and out.ndim == 2:
        out = np.asfortranarray(out) if fdp.ConsumeBool() else out[:, ::-1]  # not C-contiguous
    return out


def env_step(data: bytes) -> None:
    """``FlapMavVectorEnv``: construction with odd settings, reset with odd seeds and masks,
    and steps with arbitrary actions (any float, shape and dtype)."""
    fdp = atheris.FuzzedDataProvider(data)
    task = fdp.PickValueInList([*TASKS, "hover", ""])
    n = fdp.PickValueInList([1, 2, 3, 1, 2, 3, 0, -1])
    kwargs: dict[str, Any] = {
        "autoreset_mode": fdp.PickValueInList(
            [*AutoresetMode, *AutoresetMode, "NextStep", "SameStep", "Disabled", "next_step", 3]
        ),
        "copy": fdp.ConsumeBool(),
        "threads": fdp.PickValueInList([0, 1, 2]),
        "actuation": fdp.PickValueInList(["impedance", "scfm", "impedance", "scfm", "x"]),
        "cycles_per_step": fdp.PickValueInList([1, 2, 1, 2, 1, 2, 0, -1, 1.5, True]),
    }
    if fdp.ConsumeBool():
        kwargs["duration_s"] = fdp.PickValueInList(
            [None, 0.05, 0.1, 0.5, 0.0, -1.0, math.nan, math.inf, 1e-300, 5e-324]
        )
    for _ in range(fdp.ConsumeIntInRange(0, 4)):
        name = fdp.PickValueInList(_ENV_SETTINGS)
        kwargs[name] = [_float(fdp) for _ in range(fdp.ConsumeIntInRange(0, 4))] if name == "preview_s" else _float(fdp)
    if fdp.ConsumeIntInRange(0, 3) == 0:
        kwargs["params"] = _params_overrides(fdp, 3)
    env = None
    with refused_cleanly():
        env = FlapMavVectorEnv(task, n, **kwargs)
    if env is None:
        return
    shape = (env.num_envs, env.action_dim)
    try:
        for _ in range(fdp.ConsumeIntInRange(1, 12)):
            what = fdp.ConsumeIntInRange(0, 7)
            if what == 0:
                seed: Any = (
                    _seed_value(fdp)
                    if fdp.ConsumeBool()
                    else [_seed_value(fdp) for _ in range(fdp.ConsumeIntInRange(0, env.num_envs + 1))]
                )
                options: Any = None
                if fdp.ConsumeBool():
                    options = {
                        "reset_mask": _array(fdp, (env.num_envs,))
                        if fdp.ConsumeBool()
                        else np.array([fdp.ConsumeBool() for _ in range(env.num_envs)])
                    }
                with refused_cleanly():
                    obs, _ = env.reset(seed=seed, options=options)
                    finite("reset's observation", obs)
            else:
                actions = (
                    _array(fdp, shape)
                    if what <= 3
                    else np.clip(
                        np.array(
                            [[fdp.ConsumeFloatInRange(-1, 1) for _ in range(shape[1])] for _ in range(shape[0])],
                            dtype=np.float32,
                        ),
                        -1,
                        1,
                    )
                )
                with refused_cleanly():
                    obs, reward, terminated, truncated, info = env.step(actions)
                    finite("step's observation", obs)
                    finite("step's reward", reward)
                    finite("step's info", {k: v for k, v in info.items() if not k.startswith("final_obs")})
                    for i, final in enumerate(info.get("final_obs", [])):
                        if final is not None:
                            finite(f"final_obs[{i}]", final)
    finally:
        env.close()


# ---------------------------------------------------------------------------------------------
# The SB3 adapter


def _indices(fdp: atheris.FuzzedDataProvider, n: int) -> Any:
    return fdp.PickValueInList(
        [None, 0, n - 1, n, -1, [0], [0, 0], [n], range(n), [], 1.5, True, "0", [None], np.int64(0)]
    )


def _odd_value(fdp: atheris.FuzzedDataProvider) -> Any:
    return fdp.PickValueInList(
        [
            None,
            0,
            1,
            2,
            -1,
            2**64,
            math.nan,
            math.inf,
            "x",
            "",
            "mim",
            [],
            {},
            object(),
            np.zeros(3, np.float32),
            True,
            0.5,
        ]
    )


def sb3_adapter(data: bytes) -> None:
    """``flapmav_env.envs.sb3.FlapMavVecEnv``: seed, reset, step_async/step_wait, env_method,
    get_attr and set_attr with odd arguments."""
    from flapmav_env.envs.sb3 import FlapMavVecEnv

    fdp = atheris.FuzzedDataProvider(data)
    env_id = fdp.PickValueInList(
        [env_id_of("Hover"), env_id_of("Square"), env_id_of("RandomWaypoints"), "CartPole-v1", "FlapMAV-Hover-v3"]
    )
    n = fdp.PickValueInList([1, 2, 3])
    kwargs: dict[str, Any] = {}
    if fdp.ConsumeBool():
        kwargs["duration_s"] = fdp.PickValueInList([0.04, 0.1, 0.5])
    if fdp.ConsumeBool():
        kwargs["actuation"] = "scfm"
    venv = None
    with refused_cleanly():
        venv = FlapMavVecEnv(env_id, n, **kwargs)
    if venv is None:
        return
    shape = (n, venv.action_space.shape[0])
    given: set[Any] = set()  # attributes set_attr gave a value, which get_attr returns as it is (NaN too)
    try:
        for _ in range(fdp.ConsumeIntInRange(1, 14)):
            what = fdp.ConsumeIntInRange(0, 9)
            with refused_cleanly():
                if what == 0:
                    venv.seed(_seed_value(fdp))
                elif what == 1:
                    finite("reset", venv.reset())
                elif what <= 4:
                    actions = (
                        _array(fdp, shape)
                        if what == 2
                        else np.array(
                            [[fdp.ConsumeFloatInRange(-1, 1) for _ in range(shape[1])] for _ in range(n)],
                            dtype=np.float32,
                        )
                    )
                    try:
                        venv.step_async(actions)
                    finally:
                        if fdp.ConsumeIntInRange(0, 7) != 0:  # sometimes a step_wait without its step_async
                            try:
                                obs, reward, dones, infos = venv.step_wait()
                            except RuntimeError as err:
                                if "step_async" not in str(err):
                                    raise
                            else:
                                finite("step_wait obs", obs)
                                finite("step_wait reward", reward)
                                for i, info in enumerate(infos):
                                    finite(f"infos[{i}]", dict(info))
                elif what == 5:
                    name = fdp.PickValueInList(
                        ["reset", "render", "baseline_action", "step", "close", "__init__", "", 3]
                    )
                    args: list[Any] = [_odd_value(fdp) for _ in range(fdp.ConsumeIntInRange(0, 2))]
                    if name == "baseline_action" and fdp.ConsumeBool():
                        args = [
                            fdp.PickValueInList(["mim", "scfm"]),
                            np.zeros(venv.observation_space.shape, np.float32),
                        ]
                    method_kwargs = {"seed": _seed_value(fdp)} if name == "reset" and fdp.ConsumeBool() else {}
                    try:
                        finite("env_method", venv.env_method(name, *args, indices=_indices(fdp, n), **method_kwargs))
                    except (
                        AttributeError,
                        IndexError,
                    ) as err:  # no such method, an index out of range: SB3's own errors
                        _check_message(err)
                elif what in (6, 7):
                    name = fdp.PickValueInList(
                        [
                            "render_mode",
                            "num_envs",
                            "threads",
                            "copy",
                            "task",
                            "autoreset_mode",
                            "foo",
                            "",
                            3,
                            "_obs",
                            "closed",
                        ]
                    )
                    try:
                        values = venv.get_attr(name, indices=_indices(fdp, n))
                        if name not in given:
                            finite("get_attr", [v for v in values if isinstance(v, (int, float, np.ndarray))])
                    except (AttributeError, IndexError) as err:
                        _check_message(err)
                else:
                    name = fdp.PickValueInList(["render_mode", "threads", "copy", "foo", "my_flag", "", 3])
                    given.add(name)
                    try:
                        venv.set_attr(name, _odd_value(fdp), indices=_indices(fdp, n))
                    except IndexError as err:
                        _check_message(err)
    finally:
        venv.close()


# ---------------------------------------------------------------------------------------------
# The server


class _Context:
    """What the servicer needs of a gRPC context, in process."""

    def peer(self) -> str:
        return "fuzz:0"

    def abort(self, code: Any, message: str) -> None:
        raise RuntimeError(f"aborted: {code}: {message}")

    def cancel(self) -> None:
        pass


_PAYLOADS = [
    "floats",
    "doubles",
    "int8s",
    "int32s",
    "int64s",
    "uint8s",
    "uint32s",
    "uint64s",
    "bools",
    "strings",
    "protos",
]
_SETTING_NAMES = [
    "task",
    "num_envs",
    "seed",
    "autoreset_mode",
    "reset_mask",
    "duration_s",
    "w_energy",
    "preview_s",
    "actuation",
    "init_lateral",
    "cycles_per_step",
    "params.rho",
    "params.substeps_per_cycle",
    "params.airflow",
    "render_mode",
    "gains",
    "unknown",
    "",
]


def _tensor(fdp: atheris.FuzzedDataProvider, pb: Any) -> Any:
    """A hostile dm_env_rpc Tensor: any payload kind, any values (NaN too), a shape that
    may not match the payload's length, may be huge or negative, or hold several -1s."""
    t = pb.Tensor()
    kind = fdp.PickValueInList(_PAYLOADS)
    count = fdp.PickValueInList([0, 1, 1, 1, 2, 3, 5, 10])
    if kind in ("floats", "doubles"):
        getattr(t, kind).array.extend(_float(fdp) for _ in range(count))
    elif kind == "bools":
        t.bools.array.extend(fdp.ConsumeBool() for _ in range(count))
    elif kind == "strings":
        t.strings.array.extend(
            fdp.PickValueInList(["FlapMAV-Hover-v4", "same_step", "scfm", "", "\x00", "é"]) for _ in range(count)
        )
    elif kind == "protos":
        t.protos.array.add().Pack(pb.Tensor())
    else:
        bits = {"int8s": 8, "int32s": 32, "int64s": 64, "uint8s": 8, "uint32s": 32, "uint64s": 64}[kind]
        signed = not kind.startswith("u")
        lo, hi = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
        values = [fdp.PickValueInList([0, 1, 2, 3, lo, hi, -1 if signed else 7]) for _ in range(count)]
        if bits == 8:
            getattr(t, kind).array = bytes(v & 0xFF for v in values)
        else:
            getattr(t, kind).array.extend(values)
    shape_kind = fdp.ConsumeIntInRange(0, 5)
    if shape_kind == 1:
        t.shape.append(count)
    elif shape_kind == 2:
        t.shape.extend([fdp.PickValueInList([1, 2, 5, -1]) for _ in range(2)])
    elif shape_kind >= 3:
        t.shape.extend(
            fdp.PickValueInList([0, 1, 2, 3, -1, -2, 2**20, 2**31 - 1, -(2**31)])
            for _ in range(fdp.ConsumeIntInRange(1, 4))
        )
    return t


def _check_response(response: Any, pb: Any) -> Any:
    """The response as sent: a valid message, an error status that is not INTERNAL or
    UNKNOWN, or a payload whose tensors are finite."""
    from google.rpc import code_pb2

    from flapmav_env.serving import wire

    if not isinstance(response, pb.EnvironmentResponse):
        raise Crash(f"the response is a {type(response).__name__}, not an EnvironmentResponse")
    sent = pb.EnvironmentResponse.FromString(response.SerializeToString())
    kind = sent.WhichOneof("payload")
    if kind is None:
        raise Crash("the response has no payload and no error")
    if kind == "error":
        if sent.error.code in (code_pb2.OK, code_pb2.INTERNAL, code_pb2.UNKNOWN):
            raise Crash(f"error status {code_pb2.Code.Name(sent.error.code)}: {sent.error.message}")
        if not sent.error.message.strip() or "\n" in sent.error.message.strip():
            raise Crash(f"error message not one line: {sent.error.message!r}")
    elif kind == "step":
        for uid, tensor in sent.step.observations.items():
            finite(f"observation uid {uid}", wire.unpack(tensor))
    return sent


def _create(pb: Any, num_envs: int = 2, **more: Any) -> Any:
    from flapmav_env.serving import wire

    settings = {"task": wire.pack(np.str_(env_id_of("Hover"))), "num_envs": wire.pack(np.int64(num_envs))}
    settings.update({k: wire.pack(np.asarray(v)) for k, v in more.items()})
    return pb.EnvironmentRequest(create_world=pb.CreateWorldRequest(settings=settings))


def _valid_step(pb: Any, num_envs: int, action_dim: int) -> Any:
    from flapmav_env.serving import wire

    request = pb.StepRequest(requested_observations=range(1, len(wire.OBSERVATION_NAMES) + 1))
    request.actions[wire.ACTION_UID].CopyFrom(wire.pack(np.zeros((num_envs, action_dim), np.float32)))
    return pb.EnvironmentRequest(step=request)


_SERVICER: Any = None


def _servicer() -> Any:
    global _SERVICER
    if _SERVICER is None:
        from flapmav_env.serving.server import Limits, Servicer

        _SERVICER = Servicer(
            Limits(max_vehicles=8, max_worlds=8, max_connections=4, max_message_bytes=2**20), world_threads=1
        )
    return _SERVICER


def server_request(data: bytes) -> None:
    """The server's request decoding, in process: a connection creates and joins a world of
    2 vehicles, then sends either ``data`` itself parsed as an ``EnvironmentRequest`` (a
    world name of ``"w"`` stands for the world's own), or a sequence of well-formed
    requests (create, join, step, reset, reset_world, leave, destroy) drawn from ``data``
    with hostile tensors; every response must be valid, and afterwards a valid step must
    still work and the connection's worlds go when it ends."""
    from dm_env_rpc.v1 import dm_env_rpc_pb2 as pb
    from google.protobuf.message import DecodeError

    from flapmav_env.serving import wire
    from flapmav_env.serving.server import Connection

    servicer = _servicer()
    conn = Connection(0, _Context(), "fuzz:0")
    try:
        created = _check_response(servicer.respond(conn, _create(pb)), pb)
        name = created.create_world.world_name
        _check_response(
            servicer.respond(conn, pb.EnvironmentRequest(join_world=pb.JoinWorldRequest(world_name=name))), pb
        )
        action_dim = conn.joined.env.action_dim
        requests: list[Any] = []
        if data[:1] == b"R":  # raw bytes as a request
            try:
                request = pb.EnvironmentRequest.FromString(data[1:])
            except (DecodeError, RecursionError, ValueError):
                return
            kind = request.WhichOneof("payload")
            if kind is not None:
                inner = getattr(request, kind)
                if getattr(inner, "world_name", None) == "w":
                    inner.world_name = name
            requests.append(request)
        else:
            fdp = atheris.FuzzedDataProvider(data[1:])
            for _ in range(fdp.ConsumeIntInRange(1, 8)):
                requests.append(_hostile_request(fdp, pb, name, action_dim))
        for request in requests:
            _check_response(servicer.respond(conn, request), pb)
        # It keeps serving: a new world of its own steps.
        servicer._leave_world(conn)
        created = _check_response(servicer.respond(conn, _create(pb, 1)), pb)
        if created.WhichOneof("payload") != "create_world":  # max_worlds reached by the requests above is fine
            if created.error.code != 8:  # RESOURCE_EXHAUSTED
                raise Crash(f"a valid CreateWorld was refused: {created.error.message}")
            return
        _check_response(
            servicer.respond(
                conn, pb.EnvironmentRequest(join_world=pb.JoinWorldRequest(world_name=created.create_world.world_name))
            ),
            pb,
        )
        for _ in range(2):
            reply = _check_response(servicer.respond(conn, _valid_step(pb, 1, action_dim)), pb)
            if reply.WhichOneof("payload") != "step":
                raise Crash(f"a valid step was refused after hostile requests: {reply.error.message}")
        del wire
    finally:
        servicer._disconnect(conn)
        if servicer.world_count != 0:
            raise Crash(f"{servicer.world_count} world(s) outlived their connection")


def _hostile_request(fdp: atheris.FuzzedDataProvider, pb: Any, name: str, action_dim: int) -> Any:
    from flapmav_env.serving import wire

    kind = fdp.ConsumeIntInRange(0, 9)
    world = fdp.PickValueInList([name, name, "", "world-0000000000000000", "w" * 300])
    if kind == 0:
        settings: dict[str, Any] = {}
        if fdp.ConsumeIntInRange(0, 3):
            settings["task"] = wire.pack(
                np.str_(fdp.PickValueInList([env_id_of("Hover"), env_id_of("Turn"), "Hover", ""]))
            )
        if fdp.ConsumeIntInRange(0, 3):
            settings["num_envs"] = wire.pack(np.int64(fdp.PickValueInList([1, 2, 8, 9, 0, -1, 2**62])))
        for _ in range(fdp.ConsumeIntInRange(0, 3)):
            settings[fdp.PickValueInList(_SETTING_NAMES)] = _tensor(fdp, pb)
        return pb.EnvironmentRequest(create_world=pb.CreateWorldRequest(settings=settings))
    if kind == 1:
        return pb.EnvironmentRequest(join_world=pb.JoinWorldRequest(world_name=world))
    if kind <= 5:
        request = pb.StepRequest(
            requested_observations=[
                fdp.PickValueInList([1, 2, 7, 8, 30, 0, 2**64 - 1, 2**31 - 1])
                for _ in range(fdp.ConsumeIntInRange(0, 4))
            ]
        )
        if kind == 2:
            request.actions[wire.ACTION_UID].CopyFrom(
                wire.pack(
                    np.clip(
                        np.array(
                            [[fdp.ConsumeFloatInRange(-1, 1) for _ in range(action_dim)] for _ in range(2)], np.float32
                        ),
                        -1,
                        1,
                    )
                )
            )
        elif kind == 3 or fdp.ConsumeBool():
            request.actions[fdp.PickValueInList([wire.ACTION_UID, wire.ACTION_UID, 0, 2, 2**64 - 1])].CopyFrom(
                _tensor(fdp, pb)
            )
        return pb.EnvironmentRequest(step=request)
    settings = {
        fdp.PickValueInList(["seed", "reset_mask", "seed", "other"]): _tensor(fdp, pb)
        for _ in range(fdp.ConsumeIntInRange(0, 2))
    }
    if kind == 6:
        return pb.EnvironmentRequest(reset=pb.ResetRequest(settings=settings))
    if kind == 7:
        return pb.EnvironmentRequest(reset_world=pb.ResetWorldRequest(world_name=world, settings=settings))
    if kind == 8:
        return pb.EnvironmentRequest(leave_world=pb.LeaveWorldRequest())
    return pb.EnvironmentRequest(destroy_world=pb.DestroyWorldRequest(world_name=world))


#: Crashes found and not yet fixed: the target, the exception's type name, a piece of its
#: message, and where the bug is. Their inputs are committed under ``crashes/<target>/``
#: (named ``<id>-...``) and replayed as strict xfails; a campaign tolerates them so that one
#: known bug does not stop it from finding the next. Empty: the five found by the first
#: campaigns (int-overflow, init-offset-inf, batch-nan, hover-start-nan, toml-multiline)
#: are fixed, and their inputs replay as plain regressions.
KNOWN_ISSUES: list[dict[str, Any]] = []


def known_issue(target: str, err: BaseException) -> dict[str, Any] | None:
    """The entry of :data:`KNOWN_ISSUES` that ``err``, raised by ``target``, is, if any."""
    for issue in KNOWN_ISSUES:
        matches = (issue["match"],) if isinstance(issue["match"], str) else issue["match"]
        if target in issue["targets"] and type(err).__name__ == issue["type"] and any(m in str(err) for m in matches):
            return issue
    return None


#: Every target by name, in the order of the campaign.
TARGETS: dict[str, Callable[[bytes], None]] = {
    "config_toml": config_toml,
    "config_json": config_json,
    "waypoints": waypoints,
    "stroke_average": stroke_average,
    "trim": trim,
    "env_step": env_step,
    "sb3_adapter": sb3_adapter,
    "server_request": server_request,
}
