"""Gymnasium environments of the flapping-wing vehicle, backed by the Rust batch.

Each task is registered as ``FlapMAV-<Task>-v0`` (Hover, Square, Line, Circle,
TakeoffDescent, Forward, RandomWaypoints), both as a single :class:`FlapMavEnv` and as a
native :class:`FlapMavVectorEnv` (``gymnasium.make_vec(id, num_envs=N)``), which steps all
N vehicles in Rust in one call with the GIL released. Both run the same Rust code, so N
single environments and one vector of N step alike, observation for observation.

Observation (float32, 29; world axes unless said):

=======  =====================================================================  =======
index    meaning                                                                unit
=======  =====================================================================  =======
0-2      position error p - p_ref                                              m
3-5      velocity error: mean velocity over the last stroke cycle - v_ref      m/s
6-11     attitude: first two columns of the body-to-world rotation matrix      1
12-14    mean body rates over the last cycle                                   rad/s
15-16    filtered log10(k_rot / k_op), right and left wing                     1
17-18    filtered psi0, right and left wing                                    rad
19       filtered stroke bias beta_phi                                         rad
20-28    reference preview p_ref(t + tau) - p_ref(t), tau in ``preview_s``     m
=======  =====================================================================  =======

Action (float32 in [-1, 1], mapped linearly onto the control ranges of MODEL.md §2.4, §6):

- ``actuation="impedance"`` (default), 5 values: log10(k_rot) of the right and left wing
  over [log10 2e-3, log10 2e-2], psi0 of each wing over [-20, 20] deg, and the stroke bias
  beta_phi over [-15, 15] deg. The stroke stays at 60 deg, 25 Hz, delta = 0.5.
- ``actuation="scfm"``, 4 values: omega over [28.6 pi, 57 pi] rad/s (shared by both wings so
  that they stay in phase), delta of each wing over [0.4, 0.6], and beta_phi; k_rot = k_op,
  psi0 = 0.

The commands reach the wings through the 10 Hz filters inside the cycle. An action
outside [-1, 1], or not finite, is an error (no silent clipping).

Reward per step, every term reported in ``info`` under its name::

    reward = w_alive                                                  (reward_alive; 0 when control is lost)
           - w_position * (1 - exp(-|p - p_ref| / position_scale_m))  (reward_position)
           - w_velocity * (1 - exp(-|v - v_ref| / velocity_scale_mps)) (reward_velocity)
           - w_energy * E_step / (P_hover * dt)                       (reward_energy)

Defaults: w_alive 2, w_position 1, position_scale_m 0.25, w_velocity 0.2,
velocity_scale_mps 1, w_energy 0.5. The tracking penalties are bounded, so a step under
control is always worth more than none and an agent never gains by ending an episode early.

E_step (``energy_J``) is the energy of the step from the energy model of MODEL.md §4, the
same as the benchmark tables'; P_hover is the hover power of both wings at k_op, so the
energy term is about ``w_energy`` while hovering. The step that ends an episode also
reports ``episode_energy_J``, ``episode_rms_error_m`` and ``episode_steps``.

An episode **terminates** when control is lost: the vehicle tilts past 60 deg, leaves the
flight box, produces a non-finite state, or strays more than ``max_error_m`` from the
reference. It **truncates** at the end of the maneuver (or ``duration``).

Keyword arguments (all optional; defaults come from the Rust core,
:func:`default_env_config`): ``cycles_per_step`` (1), ``actuation``, ``duration`` (s), the
reward weights ``w_alive``, ``w_position``, ``position_scale_m``, ``w_velocity``,
``velocity_scale_mps``, ``w_energy``, the
initial-state bounds ``init_position_m``, ``init_velocity_mps``, ``init_pitch`` (rad), ``init_lateral``,
the disturbances ``disturbance_force`` (N, steady, per episode), ``gust_force`` (N, per
step), ``disturbance_torque`` (N*m, steady), ``preview_s`` and ``max_error_m``; plus
``params`` (a :class:`flapmav_env.Params`) and ``gains`` (a flight config file or dict).
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core

TASKS = ("Hover", "Square", "Line", "Circle", "TakeoffDescent", "Forward", "RandomWaypoints")
INFO_FIELDS: tuple[str, ...] = tuple(_core.INFO_FIELDS)
_EPISODE_FIELDS = ("episode_energy_J", "episode_steps", "episode_rms_error_m")
_STEP_FIELDS = tuple(f for f in INFO_FIELDS if f not in _EPISODE_FIELDS)
_INFO_INDEX = {name: i for i, name in enumerate(INFO_FIELDS)}


def default_env_config() -> dict[str, Any]:
    """The environment settings and their defaults, from the Rust core."""
    config: dict[str, Any] = json.loads(_core.default_env_config_json())
    return config


def _batch(task: str, num_envs: int, autoreset: str, params: Any, gains: Any, config: dict[str, Any]) -> _core.BatchEnv:
    if task not in TASKS:
        raise ValueError(f"task = {task!r} is not one of {', '.join(TASKS)}")
    defaults = default_env_config()
    unknown = set(config) - set(defaults)
    if unknown:
        raise ValueError(f"unknown environment argument(s) {sorted(unknown)}; the arguments are {sorted(defaults)}")
    full = {**defaults, **config, "task": task}
    from .flight import gains_json

    return _core.BatchEnv(num_envs, json.dumps(full), params=params, gains_json=gains_json(gains), autoreset=autoreset)


def _info_dict(row: np.ndarray, ended: bool) -> dict[str, Any]:
    info: dict[str, Any] = {name: float(row[i]) for i, name in enumerate(INFO_FIELDS) if name in _STEP_FIELDS}
    info["lost_control"] = bool(info["lost_control"])
    if ended:
        for name in _EPISODE_FIELDS:
            value = row[INFO_FIELDS.index(name)]
            info[name] = int(value) if name == "episode_steps" else float(value)
    return info


def _spaces(batch: _core.BatchEnv) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(batch.obs_dim,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(batch.action_dim,), dtype=np.float32)
    return obs, act


class FlapMavEnv(gym.Env[np.ndarray, np.ndarray]):
    """One flapping-wing vehicle flying a task. See the module docs for spaces and reward."""

    metadata = {"render_modes": []}

    def __init__(self, task: str = "Hover", *, params: _core.Params | None = None, gains: Any = None, **config: Any):
        self.task = task
        self._batch = _batch(task, 1, "disabled", params, gains, config)
        self.observation_space, self.action_space = _spaces(self._batch)
        self._obs = np.zeros((1, self._batch.obs_dim), dtype=np.float32)
        self._final_obs = np.zeros_like(self._obs)
        self._reward = np.zeros(1)
        self._terminated = np.zeros(1, dtype=bool)
        self._truncated = np.zeros(1, dtype=bool)
        self._info = np.zeros((1, len(INFO_FIELDS)))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._batch.reset([seed], self._obs)
        return self._obs[0].copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float32).reshape(1, -1)
        self._batch.step(a, self._obs, self._reward, self._terminated, self._truncated, self._info, self._final_obs, 1)
        ended = bool(self._terminated[0] or self._truncated[0])
        return self._obs[0].copy(), float(self._reward[0]), bool(self._terminated[0]), bool(self._truncated[0]), _info_dict(self._info[0], ended)

    def baseline_action(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The action the hand-tuned baseline ("mim" or "scfm") takes on ``obs``."""
        out = np.zeros((1, self._batch.action_dim), dtype=np.float32)
        self._batch.baseline_actions(controller, np.asarray(obs, dtype=np.float32).reshape(1, -1), out)
        return out[0]


class FlapMavVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """N vehicles stepped together in Rust (GIL released), writing into preallocated arrays.

    ``autoreset_mode`` is NEXT_STEP (Gymnasium's default) or SAME_STEP (then ``info`` holds
    ``final_obs`` and ``final_info`` for the sub-environments that ended). ``reset(seed=s)``
    seeds sub-environment i with s + i, as ``SyncVectorEnv`` does. ``threads`` (0: all
    cores) never changes the numbers. ``copy=False`` returns the internal observation array
    itself, which the next step overwrites.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        task: str = "Hover",
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        threads: int = 0,
        copy: bool = True,
        params: _core.Params | None = None,
        gains: Any = None,
        **config: Any,
    ):
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode = {mode} is not one of NEXT_STEP, SAME_STEP")
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs} is outside the allowed range [1, inf)")
        self.task = task
        self.num_envs = num_envs
        self.threads = threads
        self.copy = copy
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        autoreset = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}[mode]
        self._batch = _batch(task, num_envs, autoreset, params, gains, config)
        self.single_observation_space, self.single_action_space = _spaces(self._batch)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        n, d = num_envs, self._batch.obs_dim
        self._obs = np.zeros((n, d), dtype=np.float32)
        self._final_obs = np.zeros((n, d), dtype=np.float32)
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._info = np.zeros((n, len(INFO_FIELDS)))
        self._done = np.ones(n, dtype=bool)  # for NEXT_STEP: which ended on the last step

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, int):
            seeds: list[int | None] = [seed + i for i in range(self.num_envs)]
        elif seed is None:
            seeds = [None] * self.num_envs
        else:
            seeds = list(seed)
        if isinstance(seed, int):
            self._np_random_seed = seed
        self._batch.reset(seeds, self._obs)
        self._done[:] = False
        return self._out(self._obs), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        was_done = self._done.copy()
        self._batch.step(a, self._obs, self._reward, self._terminated, self._truncated, self._info, self._final_obs, self.threads)
        ended = self._terminated | self._truncated
        infos: dict[str, Any] = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            stepped = ~was_done
            self._done = ended.copy()
            self._add_columns(infos, self._info, stepped, ended & stepped)
        else:
            # SAME_STEP: an ended sub-environment was reset already; its step info moves
            # into final_info, as SyncVectorEnv does.
            self._add_columns(infos, self._info, ~ended, np.zeros_like(ended))
            if ended.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended):
                    final_obs[i] = self._final_obs[i].copy()
                final_info: dict[str, Any] = {}
                self._add_columns(final_info, self._info, ended, ended)
                infos.update(final_obs=final_obs, _final_obs=ended.copy(), final_info=final_info, _final_info=ended.copy())
        return self._out(self._obs), self._reward.copy(), self._terminated.copy(), self._truncated.copy(), infos

    @staticmethod
    def _add_columns(infos: dict[str, Any], info: np.ndarray, mask: np.ndarray, episode_mask: np.ndarray) -> None:
        # One copy of the whole table per mask; each key gets a row of it. The masks
        # ("_name") are one read-only array shared by the keys they belong to.
        for fields, which in ((_STEP_FIELDS, mask), (_EPISODE_FIELDS, episode_mask)):
            if not which.any():
                continue
            columns = info.T.copy() if which.all() else np.where(which, info.T, 0.0)
            shared_mask = which.copy()
            shared_mask.flags.writeable = False
            for name in fields:
                column = columns[_INFO_INDEX[name]]
                if name == "lost_control":
                    column = column.astype(bool)
                elif name == "episode_steps":
                    column = column.astype(np.int64)
                infos[name], infos[f"_{name}"] = column, shared_mask

    def _out(self, obs: np.ndarray) -> np.ndarray:
        return obs.copy() if self.copy else obs

    def baseline_actions(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The actions the hand-tuned baseline ("mim" or "scfm") takes on ``obs`` (n x 29)."""
        obs = np.ascontiguousarray(obs, dtype=np.float32).reshape(-1, self._batch.obs_dim)
        out = np.zeros((obs.shape[0], self._batch.action_dim), dtype=np.float32)
        self._batch.baseline_actions(controller, obs, out)
        return out


def register_envs() -> None:
    """Registers ``FlapMAV-<Task>-v0`` for every task (done on import of flapmav_env)."""
    for task in TASKS:
        env_id = f"FlapMAV-{task}-v0"
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="flapmav_env.envs:FlapMavEnv",
            vector_entry_point="flapmav_env.envs:FlapMavVectorEnv",
            kwargs={"task": task},
            disable_env_checker=False,
        )

