"""stable-baselines3 adapter: the Rust batch as an SB3 ``VecEnv``.

``FlapMavVecEnv(env_id, num_envs, **env_kwargs)`` steps all vehicles in Rust in one call
(same-step autoreset, as SB3 expects): when a sub-environment's episode ends, the returned
observation is already the next episode's first, and ``infos[i]`` holds
``terminal_observation`` (the last observation of the episode that ended) and
``TimeLimit.truncated`` (True when the episode was cut by the end of the maneuver rather
than by losing control). It works under ``VecMonitor`` and ``VecNormalize``.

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

from .envs import ENV_VERSION, FlapMavVectorEnv, step_infos


def _task_of(env_id: str) -> str:
    spec = gym.spec(env_id)
    if spec.vector_entry_point != "flapmav_env.envs:FlapMavVectorEnv":
        raise ValueError(f"env_id = {env_id!r} is not a flapmav environment (FlapMAV-<Task>-v{ENV_VERSION})")
    task: str = spec.kwargs["task"]
    return task


class FlapMavVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over the Rust batch of ``env_id`` (e.g. ``"FlapMAV-Hover-v2"``)."""

    def __init__(self, env_id: str, num_envs: int, *, threads: int = 0, **env_kwargs: Any):
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs)
        self.venv = FlapMavVectorEnv(_task_of(env_id), num_envs, autoreset_mode=AutoresetMode.SAME_STEP, threads=threads, **env_kwargs)
        self.render_mode = None
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        obs, _ = self.venv.reset(seed=seeds if any(s is not None for s in seeds) else None)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        venv = self.venv
        venv.step_arrays(self._actions)
        self._actions = None
        terminated, truncated = venv._terminated, venv._truncated
        dones = terminated | truncated
        # One info per sub-environment (SB3 wants a list), each read from the Rust info
        # table only when looked up; the ones that ended get their episode's figures and
        # last observation.
        infos: list[Any] = step_infos(venv._info, dones)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = venv._final_obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return venv._obs.copy(), venv._reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices: VecEnvIndices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        # The sub-environments share their settings: one value serves each index.
        value = getattr(self, attr_name) if attr_name == "render_mode" else getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if indices is not None and len(self._indices(indices)) != self.num_envs:
            raise ValueError("the sub-environments share their settings; set_attr applies to all of them")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def baseline_actions(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The actions of the hand-tuned baseline ("mim" or "scfm") on raw observations."""
        return self.venv.baseline_actions(controller, obs)
