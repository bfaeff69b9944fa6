"""RLlib's side of the environments: a creator for ``ray.tune.register_env`` that builds
the native vector env inside each env runner, with seeds that never overlap across runners.
It does not import Ray: RLlib imports it.

RLlib's new API stack (checked on 2.61) builds a runner's environments with
``gym.make_vec(name, num_envs=N, vectorization_mode=...)``. With
``config.env_runners(gym_env_vectorize_mode="vector_entry_point", num_envs_per_env_runner=N)``
it calls the registered creator with its ``EnvContext`` (the ``env_config`` dict, with the
runner's ``worker_index``) and ``num_envs = N``. So each runner steps its whole batch in
one Rust call, and the Rust object is built in the runner, never pickled::

    from ray.tune.registry import register_env
    from flapmav_env.rllib import make_runner_env
    register_env("flapmav", make_runner_env)
    config.environment("flapmav", env_config={"task": "Hover", "w_energy": 2.0})

**Seeds.** RLlib resets runner w with ``seed + w``, and a vector env seeds sub-environment i
with ``seed + i`` (as ``SyncVectorEnv`` does), so runners 0 and 1 would share all streams
but one. :class:`RunnerVectorEnv` instead seeds sub-environment i of runner w from
``numpy.random.SeedSequence(seed, spawn_key=(w, i))``: a distinct 64-bit stream for every
(seed, runner, vehicle), the same on every machine (:func:`runner_seeds`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .envs import FlapMavVectorEnv


def runner_seeds(seed: int, worker_index: int, num_envs: int) -> list[int]:
    """The seeds of the ``num_envs`` sub-environments of runner ``worker_index`` in a run
    seeded ``seed``: the first 64-bit word of ``SeedSequence(seed, spawn_key=(worker_index, i))``."""
    for name, value in (("seed", seed), ("worker_index", worker_index)):
        if not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} = {value!r} must be a whole number >= 0")
    if num_envs < 1:
        raise ValueError(f"num_envs = {num_envs} must be at least 1")
    return [
        int(np.random.SeedSequence(int(seed), spawn_key=(int(worker_index), i)).generate_state(1, np.uint64)[0])
        for i in range(num_envs)
    ]


class RunnerVectorEnv(FlapMavVectorEnv):
    """:class:`flapmav_env.envs.FlapMavVectorEnv` for one env runner: an int seed given to
    ``reset`` seeds the vehicles with :func:`runner_seeds` for this ``worker_index``."""

    def __init__(self, task: str, num_envs: int, *, worker_index: int = 0, **kwargs: Any):
        super().__init__(task, num_envs, **kwargs)
        self.worker_index = worker_index

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, (int, np.integer)):
            # RLlib hands runner w the seed s + w; the stream key is (s + w, w, i), unique per vehicle.
            seeds: list[int | None] = list(runner_seeds(int(seed), self.worker_index, self.num_envs))
            return super().reset(seed=seeds, options=options)
        return super().reset(seed=seed, options=options)


def make_runner_env(config: Mapping[str, Any]) -> RunnerVectorEnv:
    """The creator to register with ``ray.tune.register_env``. ``config`` is RLlib's
    ``EnvContext``: the ``env_config`` (``task``, default "Hover", and any environment
    argument), with ``num_envs`` from RLlib; the runner's ``worker_index`` is read from it
    (an attribute of ``EnvContext``) or from the key of that name."""
    settings = dict(config)
    worker = getattr(config, "worker_index", settings.get("worker_index", 0))
    for key in ("worker_index", "num_workers", "remote", "vector_index"):  # EnvContext's own, if any
        settings.pop(key, None)
    task = settings.pop("task", "Hover")
    num_envs = settings.pop("num_envs", 1)
    return RunnerVectorEnv(task, num_envs, worker_index=worker, **settings)
