"""The in-process environments: :class:`FlapMavEnv` (one vehicle), :class:`FlapMavVectorEnv`
(N vehicles stepped together in Rust), and :class:`ArrayVectorEnv`, the Gymnasium side of
any batch that steps into :class:`~flapmav_env.envs.steps.StepBuffers` (this module's
vector env, and the remote one of :mod:`flapmav_env.serving.remote`).

Spaces, reward, episode ends and arguments are told in the package docs
(:mod:`flapmav_env.envs`).
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import _core
from . import checks
from .config import EnvConfig, env_config, flight_config
from .registry import TASKS
from .render import Pose, Renderer, tile
from .steps import EPISODE_FIELDS, INFO_COLUMN, INFO_KIND, NUMPY_TYPE, STEP_FIELDS, StepBuffers

RENDER_MODES = ("rgb_array", "human")


def _pose(batch: Any, obs: np.ndarray, i: int) -> Pose:
    """Sub-environment ``i``'s pose for the frames: its state, and the reference where the
    observed position error puts it."""
    state = json.loads(batch.state_json(i))
    return Pose.of_state(state, np.asarray(state["position"]) - obs[i, :3])


def _batch(
    task: str, num_envs: int, autoreset: str, params: Any, gains: Any, settings: dict[str, Any]
) -> _core.BatchEnv:
    if task not in TASKS:
        raise ValueError(f"task = {task!r} is not one of {', '.join(TASKS)}")
    config = env_config(task=task, **settings)
    return _core.BatchEnv(num_envs, config, params=params, flight=flight_config(gains), autoreset=autoreset)


def _render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode = {render_mode!r} is not one of None, {', '.join(map(repr, RENDER_MODES))}")
    if (
        render_mode == "human"
        and sys.platform.startswith("linux")
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    ):
        raise ValueError(
            "render_mode = 'human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; use 'rgb_array'"
        )
    return render_mode


def _params(params: _core.Params | Mapping[str, Any] | None) -> _core.Params | None:
    """The vehicle: a :class:`Params`, or one made from a dict of its fields."""
    if not isinstance(params, Mapping):
        return params
    return _core.Params(**params)


def _render_fps(params: _core.Params | None, config: EnvConfig) -> float:
    """Frames per second of wall time in real time: one frame per step of cycles_per_step stroke cycles."""
    p = params if params is not None else _core.Params()
    return p.stroke_omega / (2 * math.pi) / config.cycles_per_step


class _Window:
    """A matplotlib window that shows frames, for render_mode="human"."""

    def __init__(self, fps: float):
        import matplotlib.pyplot as plt

        self._plt, self._fps = plt, fps
        self._image: Any = None

    def show(self, frame: np.ndarray) -> None:
        if self._image is None:
            fig = self._plt.figure("flapmav")
            self._image = fig.add_axes((0, 0, 1, 1)).imshow(frame)
            fig.axes[0].set_axis_off()
            self._plt.show(block=False)
        else:
            self._image.set_data(frame)
        self._plt.pause(1.0 / self._fps)


class FlapMavEnv(gym.Env[np.ndarray, np.ndarray]):
    """One flapping-wing vehicle flying a task. See the package docs for spaces and reward.

    One thread at a time: a ``reset`` or ``step`` while another thread is inside one raises
    ``RuntimeError`` (the core steps with the GIL released); give each thread its own env.
    ``buffers`` (:class:`~flapmav_env.envs.steps.StepBuffers`, one row) hold the last step."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": _render_fps(None, EnvConfig())}

    def __init__(
        self,
        task: str = "Hover",
        *,
        render_mode: str | None = None,
        params: _core.Params | Mapping[str, Any] | None = None,
        gains: Any = None,
        **config: Any,
    ):
        params = _params(params)
        self.task = task
        self.render_mode = _render_mode(render_mode)
        self._batch = _batch(task, 1, "disabled", params, gains, config)
        self.metadata = {**self.metadata, "render_fps": _render_fps(params, self._batch.config)}
        self._renderer = Renderer(params) if render_mode else None
        self._window: _Window | None = None
        self.observation_space, self.action_space = checks.spaces(self._batch.obs_dim, self._batch.action_dim)
        self.buffers = StepBuffers.zeros(1, self._batch.obs_dim)
        self._closed = False
        self._one_thread = checks.OneThread(self)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if self._closed:
            raise RuntimeError("reset() after close(): make a new environment")
        seed = None if seed is None else checks.seed(seed)
        with self._one_thread("reset"):
            super().reset(seed=seed)
            self._batch.reset([seed], self.buffers.obs)
            if self._renderer is not None:
                self._after_step()
            return self.buffers.obs[0].copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Gymnasium's step: holds ``action`` (checked: finite, in [-1, 1]) for
        ``cycles_per_step`` stroke cycles; returns ``(obs, reward, terminated, truncated,
        info)``, the info with every reward term and the fields of ``INFO_FIELDS``."""
        if self._closed:
            raise RuntimeError("step() after close(): make a new environment")
        a = checks.actions(action, cast(tuple[int, ...], self.action_space.shape)).reshape(
            1, -1
        )  # not the batch's: another thread may hold it
        b = self.buffers
        with self._one_thread("step"):
            self._batch.step(a, b.obs, b.reward, b.terminated, b.truncated, b.info, b.final_obs, 1)
            if self._renderer is not None:
                self._after_step()
            return b.obs[0].copy(), float(b.reward[0]), bool(b.terminated[0]), bool(b.truncated[0]), b.step_info(0)

    def _after_step(self) -> None:
        # The path of the frames, and the window of the "human" mode.
        assert self._renderer is not None
        self._pose = _pose(self._batch, self.buffers.obs, 0)
        self._renderer.record(self._pose)
        if self.render_mode == "human":
            self.render()

    # gymnasium 1.2 (which Ray pins) types frames as an unbound TypeVar, RenderFrame.
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """The current frame (:mod:`flapmav_env.envs.render`) as an RGB array under
        ``render_mode="rgb_array"``; under ``"human"`` it is shown in a window (each step
        does that itself); with no render mode, None."""
        if self._renderer is None:
            return None
        frame = self._renderer.frame(self._pose)
        if self.render_mode == "human":
            if self._window is None:
                self._window = _Window(self.metadata["render_fps"])
            self._window.show(frame)
            return None
        return frame

    def close(self) -> None:
        self._closed = True

    def model(self) -> dict[str, Any]:
        """The vehicle model of the current episode: a draw of the ``randomize`` setting, or
        the environment's own ``params`` (as :meth:`FlapMavVectorEnv.model` gives it)."""
        return json.loads(self._batch.model_json(0))

    def baseline_action(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The action the hand-tuned baseline (one of ``flapmav_env._core.CONTROLLERS``) takes on ``obs``."""
        out = np.zeros((1, cast(tuple[int, ...], self.action_space.shape)[0]), dtype=np.float32)
        obs = checks.observations(obs, cast(tuple[int, ...], self.observation_space.shape)[0], single=True)
        with self._one_thread("baseline_action"):
            self._batch.baseline_actions(controller, obs, out)
        return out[0]


class ArrayVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """The Gymnasium side of a batch of vehicles whose step writes into ``buffers``
    (:class:`~flapmav_env.envs.steps.StepBuffers`): the observations, rewards, flags, the
    info table and the final observations. A subclass resets and steps the batch
    (:meth:`reset_batch`, :meth:`step_batch`); this class checks the arguments, holds one
    thread at a time, and turns the buffers into what :meth:`step` returns under each
    autoreset mode. :class:`FlapMavVectorEnv` steps the Rust batch in process, and
    :class:`flapmav_env.serving.remote.RemoteVectorEnv` a world on a server: the same
    buffers give the same returns, bit for bit."""

    def init_buffers(
        self, num_envs: int, obs_dim: int, action_dim: int, autoreset_mode: AutoresetMode | str, copy: bool
    ) -> None:
        """Sets the sizes and spaces and allocates ``buffers``: a subclass calls it once it
        knows them."""
        self.num_envs, self.obs_dim, self.action_dim = num_envs, obs_dim, action_dim
        self.copy = copy
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space, self.single_action_space = checks.spaces(obs_dim, action_dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.buffers = StepBuffers.zeros(num_envs, obs_dim)
        self._done = np.ones(num_envs, dtype=bool)  # for NEXT_STEP: which ended on the last step
        self._one_thread = checks.OneThread(self)

    def reset_batch(self, seeds: list[int | None], mask: np.ndarray | None) -> None:
        """Resets the vehicles (those of ``mask``, or all) with their ``seeds`` (checked,
        one per vehicle), writing their first observations into ``buffers.obs``."""
        raise NotImplementedError

    def step_batch(self, actions: np.ndarray) -> None:
        """Steps the batch on ``actions`` (checked: float32, num_envs x action_dim) into ``buffers``."""
        raise NotImplementedError

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every sub-environment (seed: an int s seeds sub-environment i with s + i, or
        one seed each), or those of ``options["reset_mask"]``."""
        if self.closed:
            raise RuntimeError("reset() after close(): make a new environment")
        seeds = checks.vector_seeds(seed, self.num_envs)
        mask = checks.reset_mask(options, self.num_envs)
        with self._one_thread("reset"):
            if isinstance(seed, int):
                self._np_random_seed = seed
            self.reset_batch(seeds, mask)
            self._done[slice(None) if mask is None else mask] = False
            return self._out(self.buffers.obs), {}

    def step_arrays(self, actions: np.ndarray) -> StepBuffers:
        """Steps the batch into ``buffers`` and builds nothing else: the fast path under
        :meth:`step` and the SB3 adapter. Returns the buffers, which the next step
        overwrites."""
        if self.closed:
            raise RuntimeError("step() after close(): make a new environment")
        a = checks.actions(actions, (self.num_envs, self.action_dim))
        with self._one_thread("step"):  # held already when called by step()
            self.step_batch(a)
        return self.buffers

    def frames(self, indices: list[int] | None = None) -> list[np.ndarray]:
        """The frame of each sub-environment (of those in ``indices``); empty without a render mode."""
        return []

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        with self._one_thread("step"):
            return self._step(actions)

    def _step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        stepped = ~self._done
        b = self.step_arrays(actions)
        ended = b.ended()
        any_ended = np.count_nonzero(ended) > 0
        infos: dict[str, Any] = {}
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            # NEXT_STEP: a sub-environment that ended on the last step was reset by this
            # one, and has no step info; under DISABLED every one was stepped.
            self._done = ended
            self._add_columns(infos, b.info, stepped, ended & stepped if any_ended else None)
        else:
            # SAME_STEP: an ended sub-environment was reset already; its step info moves
            # into final_info, as SyncVectorEnv does.
            self._add_columns(infos, b.info, ~ended, None)
            if any_ended:
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended):
                    final_obs[i] = b.final_obs[i].copy()
                final_info: dict[str, Any] = {}
                self._add_columns(final_info, b.info, ended, ended)
                infos.update(
                    final_obs=final_obs, _final_obs=ended.copy(), final_info=final_info, _final_info=ended.copy()
                )
        return self._out(b.obs), b.reward.copy(), b.terminated.copy(), b.truncated.copy(), infos

    @staticmethod
    def _add_columns(
        infos: dict[str, Any], info: np.ndarray, mask: np.ndarray, episode_mask: np.ndarray | None
    ) -> None:
        # One copy of the whole table per mask; each key gets a row of it. The masks
        # ("_name") are one read-only array shared by the keys they belong to. No mask, or
        # one that selects nothing, adds no keys.
        for fields, which in ((STEP_FIELDS, mask), (EPISODE_FIELDS, episode_mask)):
            if which is None or (count := np.count_nonzero(which)) == 0:
                continue
            columns = info.T.copy() if count == len(which) else np.where(which, info.T, 0.0)
            shared_mask = which.copy()
            shared_mask.flags.writeable = False
            for name in fields:
                column = columns[INFO_COLUMN[name]]
                if INFO_KIND[name] != "float":
                    column = column.astype(NUMPY_TYPE[INFO_KIND[name]])
                infos[name], infos[f"_{name}"] = column, shared_mask

    def _out(self, obs: np.ndarray) -> np.ndarray:
        return obs.copy() if self.copy else obs


class FlapMavVectorEnv(ArrayVectorEnv):
    """N vehicles stepped together in Rust (GIL released), writing into preallocated arrays.

    ``autoreset_mode`` is NEXT_STEP (Gymnasium's default), SAME_STEP (then ``info`` holds
    ``final_obs`` and ``final_info`` for the sub-environments that ended) or DISABLED (a
    sub-environment whose episode ended must be reset, with
    ``reset(options={"reset_mask": mask})``, before it is stepped again). ``reset(seed=s)``
    seeds sub-environment i with s + i, as ``SyncVectorEnv`` does; with a ``reset_mask``
    only the masked ones are reset (and seeded), and the others keep their episodes. ``threads`` (0: all
    cores) never changes the numbers. ``copy=False`` returns the internal observation array
    itself, which the next step overwrites. ``num_envs`` is at most ``MAX_NUM_ENVS`` (2**20).
    One thread at a time, as :class:`FlapMavEnv`: a second thread's reset or step raises
    ``RuntimeError``; separate envs in separate threads step in parallel.
    """

    metadata = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": list(RENDER_MODES),
        "render_fps": _render_fps(None, EnvConfig()),
    }

    def __init__(
        self,
        task: str = "Hover",
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        threads: int = 0,
        copy: bool = True,
        params: _core.Params | Mapping[str, Any] | None = None,
        gains: Any = None,
        **config: Any,
    ):
        params = _params(params)
        self.render_mode = _render_mode(render_mode)
        num_envs = checks.num_envs(num_envs)
        self.task = task
        self.threads = threads
        self._batch = _batch(task, num_envs, checks.autoreset_name(autoreset_mode), params, gains, config)
        self.init_buffers(num_envs, self._batch.obs_dim, self._batch.action_dim, autoreset_mode, copy)
        self.metadata["render_fps"] = _render_fps(params, self._batch.config)
        self._renderers = [Renderer(params) for _ in range(num_envs)] if render_mode else []
        self._poses: list[Pose] = []
        self._window: _Window | None = None

    @property
    def threads(self) -> int:
        """Threads that step the batch (0: all cores), checked whenever it is set, also
        through SB3's ``set_attr``."""
        return self._threads

    @threads.setter
    def threads(self, threads: int) -> None:
        self._threads = checks.threads(threads)

    def reset_batch(self, seeds: list[int | None], mask: np.ndarray | None) -> None:
        if mask is None:
            self._batch.reset(seeds, self.buffers.obs)
        else:
            for j in np.flatnonzero(mask).tolist():
                self._batch.reset_one(j, seeds[j], self.buffers.obs[j])
        if self._renderers:
            self._after_step()

    def step_batch(self, actions: np.ndarray) -> None:
        b = self.buffers
        self._batch.step(actions, b.obs, b.reward, b.terminated, b.truncated, b.info, b.final_obs, self.threads)
        if self._renderers:
            self._after_step()

    def _after_step(self) -> None:
        self._poses = [_pose(self._batch, self.buffers.obs, i) for i in range(self.num_envs)]
        for renderer, pose in zip(self._renderers, self._poses):
            renderer.record(pose)
        if self.render_mode == "human":
            self.render()

    def action_fields(self) -> list[dict[str, Any]]:
        """The action's layout (the core's ``BatchEnv.action_fields()``): each entry's name,
        unit and the values at -1, 0 and +1 (``low``, ``hover``, ``high``)."""
        return self._batch.action_fields()

    def state(self, i: int) -> dict[str, Any]:
        """Sub-environment ``i``'s vehicle state now, as ``BatchEnv.state_json`` gives it:
        time, position, velocity, attitude (quaternion x, y, z, w), rates, each wing's psi,
        log10(k_rot) and psi0, the filtered bias and the energy so far (the replays of
        :mod:`flapmav_env.replay` record an episode from it)."""
        if not 0 <= i < self.num_envs:
            raise ValueError(f"i = {i} is outside the allowed range [0, {self.num_envs - 1}]")
        return json.loads(self._batch.state_json(i))

    def model(self, i: int) -> dict[str, Any]:
        """The vehicle model that sub-environment ``i`` flies in its current episode: a draw
        of the ``randomize`` setting (each named parameter scaled by a factor uniform in
        ``1 +- spread``, at every reset), or the environment's own ``params``."""
        if not 0 <= i < self.num_envs:
            raise ValueError(f"i = {i} is outside the allowed range [0, {self.num_envs - 1}]")
        return json.loads(self._batch.model_json(i))

    def frames(self, indices: list[int] | None = None) -> list[np.ndarray]:
        """The frame of each sub-environment (of those in ``indices``), drawn by
        :mod:`flapmav_env.envs.render`; empty without a render mode."""
        if not self._renderers:
            return []
        chosen = range(self.num_envs) if indices is None else indices
        return [self._renderers[i].frame(self._poses[i]) for i in chosen]

    def render(self) -> tuple[np.ndarray, ...] | None:  # type: ignore[override]
        """Under ``render_mode="rgb_array"``, one frame per sub-environment, as
        ``SyncVectorEnv`` gives them; under ``"human"``, the frames tiled in one window
        (each step does that itself); with no render mode, None."""
        if not self._renderers:
            return None
        frames = self.frames()
        if self.render_mode == "human":
            if self._window is None:
                self._window = _Window(self.metadata["render_fps"])
            self._window.show(tile(frames))
            return None
        return tuple(frames)

    def baseline_actions(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The actions the hand-tuned baseline (one of ``flapmav_env._core.CONTROLLERS``) takes on ``obs`` (n x OBS_DIM)."""
        obs = checks.observations(obs, self.obs_dim, single=False)
        out = np.zeros((obs.shape[0], self.action_dim), dtype=np.float32)
        with self._one_thread("baseline_actions"):
            self._batch.baseline_actions(controller, obs, out)
        return out
