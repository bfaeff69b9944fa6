"""stable-baselines3 adapter: the Rust batch as an SB3 ``VecEnv``.

``FlapMavVecEnv(env_id, num_envs, **env_kwargs)`` steps all vehicles in Rust in one call
(same-step autoreset, as SB3 expects): when a sub-environment's episode ends, the returned
observation is already the next episode's first, and ``infos[i]`` holds
``terminal_observation`` (the last observation of the episode that ended) and
``TimeLimit.truncated`` (True when the episode was cut by the end of the maneuver rather
than by losing control). It works under ``VecMonitor``, ``VecNormalize`` and
``VecVideoRecorder`` (``render_mode="rgb_array"``). ``env_method`` calls the methods of
one sub-environment (``reset``, ``baseline_action``, ``render``) on the chosen indices
alone; ``set_attr`` keeps attributes per sub-environment, except the settings of the Rust
batch, which all share.

Requires the ``train`` extra (``pip install -e .[train]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from .flapmav import ArrayVectorEnv, FlapMavVectorEnv
from .registry import REMOTE_ID, task_of, vector_creator
from .steps import step_infos


def _vector_env(
    env_id: str, num_envs: int, render_mode: str | None, threads: int, env_kwargs: dict[str, Any]
) -> ArrayVectorEnv:
    if env_id == REMOTE_ID:  # a task on a server: address=, task= and the task's arguments
        if render_mode is not None:
            raise ValueError(f"render_mode = {render_mode!r}: {REMOTE_ID} renders nothing")
        venv: ArrayVectorEnv = vector_creator(REMOTE_ID)(
            num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs
        )
        return venv
    return FlapMavVectorEnv(
        task_of(env_id),
        num_envs,
        autoreset_mode=AutoresetMode.SAME_STEP,
        render_mode=render_mode,
        threads=threads,
        **env_kwargs,
    )


class FlapMavVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over the Rust batch of ``env_id`` (e.g. ``"FlapMAV-Hover-v4"``), in
    this process, or on a server with ``"FlapMAV-Remote-v0"`` (``address=``, ``task=``)."""

    def __init__(
        self, env_id: str, num_envs: int, *, render_mode: str | None = None, threads: int = 0, **env_kwargs: Any
    ):
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs)
        self.venv = _vector_env(env_id, num_envs, render_mode, threads, self.env_kwargs)
        self.spec = gym.spec(env_id)  # VecMonitor logs its id
        self.render_mode = render_mode
        # Attributes set on some sub-environments only (set_attr with indices).
        self._own_attrs: list[dict[str, Any]] = [{} for _ in range(num_envs)]
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seeds the next reset: sub-environment i with ``seed + i`` (SB3's rule), so that
        every one must be a whole number in [0, 2**64); a random one for None."""
        ok = (
            isinstance(seed, (int, np.integer))
            and not isinstance(seed, (bool, np.bool_))
            and 0 <= int(seed) <= 2**64 - self.num_envs
        )
        if seed is not None and not ok:
            raise ValueError(
                f"seed = {seed!r} is outside the allowed range: whole numbers in [0, 2**64 - num_envs] = [0, {2**64 - self.num_envs}]"
            )
        return super().seed(None if seed is None else int(seed))

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        obs, _ = self.venv.reset(seed=seeds if any(s is not None for s in seeds) else None)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        b = self.venv.step_arrays(self._actions)
        self._actions = None
        terminated, truncated = b.terminated, b.truncated
        dones = terminated | truncated
        # One info per sub-environment (SB3 wants a list), each read from the Rust info
        # table only when looked up; the ones that ended get their episode's figures and
        # last observation.
        infos: list[Any] = step_infos(b.info, dones)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = b.final_obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return b.obs.copy(), b.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per sub-environment (``render_mode="rgb_array"``); SB3's ``render``
        tiles them."""
        return self.venv.frames()

    def _indices(self, indices: VecEnvIndices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        chosen = [indices] if isinstance(indices, int) else list(indices)
        for i in chosen:
            if not 0 <= i < self.num_envs:
                raise IndexError(f"indices: {i} is outside the allowed range [0, {self.num_envs})")
        return chosen

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Each sub-environment's ``attr_name``: its own value if ``set_attr`` gave it one,
        else the setting that all of them share."""
        shared = self if attr_name == "render_mode" else self.venv
        return [
            self._own_attrs[i][attr_name] if attr_name in self._own_attrs[i] else getattr(shared, attr_name)
            for i in self._indices(indices)
        ]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets ``attr_name`` on the chosen sub-environments. A setting of the Rust batch
        (one for all of them) can only be set on all; any other attribute is kept per
        sub-environment."""
        chosen = self._indices(indices)
        if hasattr(self.venv, attr_name):
            if len(set(chosen)) != self.num_envs:
                raise ValueError(
                    f"{attr_name} is shared by all {self.num_envs} sub-environments; set it with indices=None"
                )
            setattr(self.venv, attr_name, value)
            return
        for i in chosen:
            self._own_attrs[i][attr_name] = value

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Calls a method of the single-environment API (``reset``, ``baseline_action``,
        ``render``) on each chosen sub-environment alone."""
        if method_name not in _SubEnv.METHODS:
            raise AttributeError(
                f"{method_name!r} is not a method of one sub-environment (those are: {', '.join(_SubEnv.METHODS)})"
            )
        return [getattr(_SubEnv(self, i), method_name)(*method_args, **method_kwargs) for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def baseline_actions(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The actions of the hand-tuned baseline ("mim" or "scfm") on raw observations."""
        return self._local("baseline_actions").baseline_actions(controller, obs)

    def _local(self, what: str) -> FlapMavVectorEnv:
        if not isinstance(self.venv, FlapMavVectorEnv):
            raise TypeError(f"{what} runs in process only: {self.env_id} steps on a server")
        return self.venv


class _SubEnv:
    """Sub-environment ``i`` of a :class:`FlapMavVecEnv`, with the methods of the single
    environment that act on it alone."""

    METHODS = ("reset", "baseline_action", "render")

    def __init__(self, env: FlapMavVecEnv, i: int):
        self._env, self._i = env, i

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets this sub-environment only (seeded with ``seed``); the others keep their episodes."""
        venv, n = self._env.venv, self._env.num_envs
        mask = np.zeros(n, dtype=bool)
        mask[self._i] = True
        seeds: list[int | None] = [None] * n
        seeds[self._i] = seed
        obs, _ = venv.reset(seed=seeds, options={**(options or {}), "reset_mask": mask})
        return obs[self._i].copy(), {}

    def render(self) -> np.ndarray | None:
        """This sub-environment's frame (None without a render mode)."""
        frames = self._env.venv.frames([self._i])
        return frames[0] if frames else None

    def baseline_action(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The action the hand-tuned baseline ("mim" or "scfm") takes on this sub-environment's ``obs``."""
        return self._env.baseline_actions(controller, np.asarray(obs, dtype=np.float32).reshape(1, -1))[0]
