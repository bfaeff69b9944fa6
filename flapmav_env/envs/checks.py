"""The small checks every environment shares: actions, observations, seeds and sizes, the
spaces, the autoreset modes' names, and one thread at a time.

Each check fails early with a message that names the argument, its value and the allowed
range, and never clips or rounds a value it was given. The in-process environments
(:mod:`flapmav_env.envs.flapmav`), the SB3 adapter and the remote environments
(:mod:`flapmav_env.serving.remote`) call these, so that a bad argument reads the same
wherever it is given.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

#: The largest seed: the core seeds its generators with an unsigned 64-bit integer.
MAX_SEED = 2**64 - 1
#: The most vehicles one in-process vector env holds (about 1.5 kB each, with its arrays):
#: a larger batch is refused before the core tries to allocate it.
MAX_NUM_ENVS = 2**20
#: The most threads that may step a batch (0: all cores).
MAX_THREADS = 65535


def short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters, for an error message."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def actions(value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a contiguous float32 array of exactly ``shape`` (no reshaping: an array
    of the right size and the wrong shape is an error, not reinterpreted). The range [-1, 1]
    and finiteness are the core's to check, on the array it is given."""
    if type(value) is not np.ndarray or value.dtype.kind not in "fiub":
        try:
            value = np.asarray(value)
        except (ValueError, TypeError) as e:  # ragged, or not numbers at all
            raise ValueError(
                f"actions = {short(value)} is not an array of numbers of shape {shape} in [-1, 1] ({' '.join(str(e).split())})"
            ) from None
        if value.dtype.kind not in "fiub":  # complex would lose its imaginary part, strings would be parsed
            raise TypeError(
                f"actions have dtype {value.dtype}, expected real numbers (float32) of shape {shape} in [-1, 1]"
            )
    a = np.ascontiguousarray(value, dtype=np.float32)
    if a.shape != shape:
        raise ValueError(f"actions have shape {a.shape}, expected {shape}")
    return a


def observations(obs: Any, dim: int, single: bool) -> np.ndarray:
    """Observations for a baseline controller: real, finite numbers, ``dim`` of them (one
    vehicle) or rows of ``dim`` (a batch, flat or not), as a contiguous float32 n x dim."""
    try:
        a = np.asarray(obs)
    except (ValueError, TypeError) as e:
        raise ValueError(f"obs = {short(obs)} is not an array of numbers ({' '.join(str(e).split())})") from None
    if a.dtype.kind not in "fiub":
        raise TypeError(f"obs has dtype {a.dtype}, expected real numbers (float32)")
    if (a.size != dim) if single else (a.size == 0 or a.size % dim):
        raise ValueError(
            f"obs has shape {a.shape}, expected ({dim},)" if single else f"obs has shape {a.shape}, expected (n, {dim})"
        )
    a = np.ascontiguousarray(a, dtype=np.float32).reshape(-1, dim)
    if not np.isfinite(a).all():
        raise ValueError(
            f"obs holds a non-finite value (at {tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])}); observations are finite"
        )
    return a


def seed(value: Any, name: str = "seed") -> int:
    """A seed as a Python int in [0, MAX_SEED] (a NumPy integer too), or a clean error."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} = {short(value)} must be an int in [0, 2**64 - 1] or None")
    number = int(value)
    if not 0 <= number <= MAX_SEED:
        raise ValueError(f"{name} = {number} is outside the allowed range [0, 2**64 - 1]")
    return number


def vector_seeds(value: int | list[int | None] | None, n: int) -> list[int | None]:
    """Sub-environment i's seed: s + i for an int s, as ``SyncVectorEnv`` does, or one seed
    (or None) each from a list of n."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        first = seed(value)
        if first + n - 1 > MAX_SEED:
            raise ValueError(
                f"seed = {first} is outside the allowed range [0, {MAX_SEED - n + 1}] for num_envs = {n} (sub-environment i is seeded with seed + i <= 2**64 - 1)"
            )
        return [first + i for i in range(n)]
    if value is None:
        return [None] * n
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise TypeError(f"seed = {short(value)} must be an int, None or a list of num_envs = {n} seeds")
    seeds = list(cast(list[Any], value))
    if len(seeds) != n:
        raise ValueError(f"seed must be an int, None or a list of num_envs = {n} seeds, got a list of {len(seeds)}")
    return [None if s is None else seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]


def reset_mask(options: dict[str, Any] | None, n: int) -> np.ndarray | None:
    """The ``reset_mask`` of a vector reset's ``options`` (a bool array of shape (n,)), or None."""
    if options is not None and not isinstance(options, Mapping):
        raise TypeError(f"options = {short(options)} must be None or a dict (e.g. {{'reset_mask': mask}})")
    mask = (options or {}).get("reset_mask")
    if mask is None:
        return None
    mask = np.asarray(mask)
    if mask.dtype != np.bool_ or mask.shape != (n,):
        raise ValueError(
            f"reset_mask must be a bool array of shape (num_envs,) = ({n},), got {mask.dtype} {mask.shape}"
        )
    return mask


def num_envs(value: Any) -> int:
    """The number of vehicles of an in-process vector env, in [1, MAX_NUM_ENVS]."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"num_envs = {short(value)} must be an int in [1, {MAX_NUM_ENVS}]")
    if not 1 <= value <= MAX_NUM_ENVS:
        raise ValueError(f"num_envs = {value} is outside the allowed range [1, {MAX_NUM_ENVS}]")
    return int(value)


def threads(value: Any) -> int:
    """The threads that step a batch, in [0, MAX_THREADS] (0: all cores)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"threads = {short(value)} must be an int in [0, {MAX_THREADS}] (0: all cores)")
    if not 0 <= value <= MAX_THREADS:
        raise ValueError(f"threads = {value} is outside the allowed range [0, {MAX_THREADS}] (0: all cores)")
    return int(value)


def spaces(obs_dim: int, action_dim: int) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """The observation and action spaces of one vehicle (see :mod:`flapmav_env.envs`)."""
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(action_dim,), dtype=np.float32)
    return obs, act


_AUTORESET = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}


def autoreset_name(mode: AutoresetMode | str) -> str:
    """The core's name of a Gymnasium autoreset mode ("next_step", "same_step", "disabled")."""
    try:
        return _AUTORESET[AutoresetMode(mode)]
    except (ValueError, TypeError):
        allowed = ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
        raise ValueError(f"autoreset_mode = {short(mode)} is not one of {allowed}") from None


def autoreset_mode(name: str) -> AutoresetMode:
    """The Gymnasium autoreset mode of one of the core's names (:func:`autoreset_name`)."""
    modes = {v: k for k, v in _AUTORESET.items()}
    if name not in modes:
        raise ValueError(f"autoreset_mode = {name!r} is not one of {', '.join(map(repr, modes))}")
    return modes[name]


class OneThread:
    """One reset or step at a time on an environment. The core releases the GIL while it
    steps, so a second thread's call would interleave with the first on the same arrays:
    it raises ``RuntimeError`` instead (each thread needs its own environment). The same
    thread may enter again (``step`` calls ``step_arrays``).

    ``with guard("step"):`` takes the lock when called and releases it on leaving the
    block; no object is made per call (it sits on the stepping path)."""

    def __init__(self, env: Any):
        self._name = type(env).__name__
        self._lock = threading.RLock()

    def __call__(self, method: str) -> OneThread:
        if not self._lock.acquire(blocking=False):
            raise RuntimeError(
                f"{self._name} is in use by another thread: {method}() was called while another thread "
                "is resetting or stepping it; use one environment per thread"
            )
        return self

    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        self._lock.release()
