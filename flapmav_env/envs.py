"""Gymnasium environments of the flapping-wing vehicle, backed by the Rust batch.

Each task is registered as ``FlapMAV-<Task>-v4`` (Hover, Square, Line, Circle,
TakeoffDescent, Forward, Turn, RandomWaypoints; the version is ``ENV_VERSION``), both as a single :class:`FlapMavEnv` and as a
native :class:`FlapMavVectorEnv` (``gymnasium.make_vec(id, num_envs=N)``), which steps all
N vehicles in Rust in one call with the GIL released. Both run the same Rust code, so N
single environments and one vector of N step alike, observation for observation. Both
take ``render_mode`` (None, ``"rgb_array"`` or ``"human"``; the frames are
:mod:`flapmav_env.render`'s). A process that has not imported this package makes them by
their module id, ``"flapmav_env:FlapMAV-Hover-v4"``. ``FlapMAV-Remote-v0`` flies any of
them on a server (``flapmav serve``; :mod:`flapmav_env.remote`), returning the same bits.

RandomWaypoints, the task of the generalist policies, draws a new reference every episode
(``random_path`` in the core's ``env::batch``): three episodes in four a 3-D path through 3
to 5 waypoints up to 1.5 m away along X and Y (so that it needs turns) and up to 1.5 m
high, one in four a dash into forward flight at 2 to 10 m/s.

Observation (float32; world axes unless said), from the core's layout
(``flapmav_env._core.OBS_FIELDS``):

=====  =====================  ===========================================================================  =====
index  name                   meaning                                                                      unit
=====  =====================  ===========================================================================  =====
0-2    position_error_m       position error p - p_ref                                                     m
3-5    velocity_error_mps     mean velocity over the last stroke cycle minus v_ref                         m/s
6-8    ref_velocity_mps       the reference's velocity v_ref                                               m/s
9-11   ref_acceleration_mps2  the reference's acceleration a_ref                                           m/s^2
12-17  attitude               first two columns of the body-to-world rotation matrix                       1
18-20  rates                  mean body rates over the last cycle                                          rad/s
21-22  log10_krot_ratio       filtered log10(k_rot / k_op), right and left wing                            1
23-24  psi0                   filtered psi0, right and left wing                                           rad
25     bias                   filtered stroke bias beta_phi                                                rad
26-34  preview_m              reference preview p_ref(t + tau) - p_ref(t), for the three tau of preview_s  m
=====  =====================  ===========================================================================  =====

Action (float32 in [-1, 1], mapped onto the control ranges of MODEL.md §2.4 and §6 with 0
on hover, linearly on each side of it; the ranges shown are those of the default vehicle
and flight config), from the core's
layout (``BatchEnv.action_fields()``). With ``actuation="impedance"`` (the default) the
stroke stays nominal:

=====  ============  ==============================  ==============  ===================  =========  =================
index  name          meaning                         unit            at -1                at 0       at +1
=====  ============  ==============================  ==============  ===================  =========  =================
0      log10_krot_r  log10(k_rot) of the right wing  log10(N*m/rad)  -2.69897             -2.38328   -1.69897
1      log10_krot_l  log10(k_rot) of the left wing   log10(N*m/rad)  -2.69897             -2.38328   -1.69897
2      psi0_r        psi0 of the right wing          rad             -0.349066 (-20 deg)  0 (0 deg)  0.349066 (20 deg)
3      psi0_l        psi0 of the left wing           rad             -0.349066 (-20 deg)  0 (0 deg)  0.349066 (20 deg)
4      bias          stroke bias beta_phi            rad             -0.261799 (-15 deg)  0 (0 deg)  0.261799 (15 deg)
=====  ============  ==============================  ==============  ===================  =========  =================

With ``actuation="scfm"``, k_rot = k_op and psi0 = 0; omega is shared by both wings so that
they stay in phase:

=====  =======  ============================================  =====  ===================  =========  =================
index  name     meaning                                       unit   at -1                at 0       at +1
=====  =======  ============================================  =====  ===================  =========  =================
0      omega    stroke angular frequency, both wings          rad/s  89.8495              157.08     179.071
1      split_r  split-cycle fraction delta of the right wing  1      0.4                  0.5        0.6
2      split_l  split-cycle fraction delta of the left wing   1      0.4                  0.5        0.6
3      bias     stroke bias beta_phi                          rad    -0.261799 (-15 deg)  0 (0 deg)  0.261799 (15 deg)
=====  =======  ============================================  =====  ===================  =========  =================

The commands reach the wings through the 10 Hz filters inside the cycle. An action
outside [-1, 1], or not finite, is an error (no silent clipping).

Reward per step, every term reported in ``info`` under its name::

    reward = w_alive                                                   (reward_alive; 0 when control is lost)
           - w_position  * (1 - exp(-e / position_scale_m))            (reward_position: both kernels,
           - w_precision * (1 - exp(-e / precision_scale_m))            e = min(|p - p_ref|, max_error_m))
           - w_velocity  * (1 - exp(-|v - v_ref| / velocity_scale_mps)) (reward_velocity)
           - w_energy * (E_step / (P_hover * dt) - 1)                  (reward_energy)

The weights and scales are arguments (below). The position term has two kernels: the coarse
one (25 cm) pulls the vehicle back from afar, the fine one (2 cm) makes centimetres count: a
1 cm error costs 0.24 a step, as much as 12 % more power at the default ``w_energy``. The
tracking penalties are bounded (by 1.7 with the defaults), and the energy term counts only
the energy above hover's, so a step under control is worth more than none unless it spends
far more than hover power, and an agent does not gain by ending an episode early.

E_step (``energy_J``) is the energy of the step from the energy model of MODEL.md §4, the
same as the benchmark tables'; P_hover is the hover power of both wings at k_op, so the
energy term is 0 while hovering. The step that ends an episode also
reports ``episode_energy_J``, ``episode_rms_error_m`` and ``episode_steps``.

An episode **terminates** when control is lost: the vehicle tilts past the flight config's
``limits.max_tilt``, leaves its flight box (``limits.error_box_m`` around the reference),
produces a non-finite state, or strays more than ``max_error_m`` from the reference. It
**truncates** at the end of the maneuver (or ``duration_s``), exactly: the stroke cycle
that straddles the end is cut short there. ``info`` holds the fields of ``flapmav_env._core.INFO_FIELDS``.

Keyword arguments (all optional), from the core's field table (``EnvConfig.fields()``),
plus ``params`` (a :class:`flapmav_env.Params`, or a dict of its fields, as a training
config's ``[env.params]`` table gives it) and ``gains`` (a flight config file, dict
or :class:`flapmav_env.config.FlightConfig`). The arguments ``duration``,
``disturbance_force``, ``gust_force`` and ``disturbance_torque`` were renamed when their
names took their units; the old names still work, with a ``DeprecationWarning``:

=====================  =================  ====  ============================================================
argument               default            unit  meaning
=====================  =================  ====  ============================================================
task                   'Hover'            1     The task: which reference the episodes fly. Allowed: one of
                                                "Hover", "Square", "Line", "Circle", "TakeoffDescent",
                                                "Forward", "Turn", "RandomWaypoints".
actuation              'impedance'        1     What the action commands: "impedance" (k_rot, psi0,
                                                beta_phi) or "scfm" (omega, delta, beta_phi). Allowed: one
                                                of "impedance", "scfm".
cycles_per_step        1                  1     Stroke cycles per step: one action is held this long.
                                                Allowed: whole numbers in [1, 1000].
duration_s             None               s     Episode length; none: the maneuver's own. Allowed: (0, inf).
w_alive                2.0                1     Reward for each step under control. Allowed: [0, inf).
w_position             1.0                1     Largest penalty of the position error. Allowed: [0, inf).
position_scale_m       0.25               m     Position error at which its penalty reaches 63 % of
                                                w_position. Allowed: (0, inf).
w_precision            0.5                1     Largest penalty of the fine position kernel, which makes
                                                centimetres count. Allowed: [0, inf).
precision_scale_m      0.02               m     Position error at which the fine kernel's penalty reaches 63
                                                % of w_precision. Allowed: (0, inf).
w_velocity             0.2                1     Largest penalty of the velocity error. Allowed: [0, inf).
velocity_scale_mps     1.0                m/s   Velocity error at which its penalty reaches 63 % of
                                                w_velocity. Allowed: (0, inf).
w_energy               2.0                1     Reward weight of the energy above hover's, per unit of hover
                                                energy of the step. Allowed: [0, inf).
init_position_m        0.02               m     Initial position offset, uniform in +-this along X and Z.
                                                Allowed: [0, 1000000000].
init_velocity_mps      0.05               m/s   Initial velocity offset, uniform in +-this along X and Z.
                                                Allowed: [0, 1000000000].
init_pitch             0.0349066 (2 deg)  rad   Initial pitch offset, uniform in +-this. Allowed: [0,
                                                0.7853981633974483].
init_lateral           False              1     Whether the initial offsets also act along Y. The baselines
                                                do not control the lateral axis, so a lateral offset would
                                                drift uncorrected; off by default so that they are scored on
                                                what they control. Allowed: one of true, false.
disturbance_force_N    0.0                N     Standard deviation of a steady force on the body, drawn per
                                                episode and axis. Allowed: [0, inf).
gust_force_N           0.0                N     Standard deviation of a gust force, drawn per step and axis.
                                                Allowed: [0, inf).
disturbance_torque_Nm  0.0                N*m   Standard deviation of a steady torque, drawn per episode and
                                                axis. Allowed: [0, inf).
preview_s              [0.2, 0.5, 1.0]    s     Look-ahead times of the reference preview. Allowed: [0,
                                                inf).
max_error_m            2.0                m     A tracking error beyond this loses control. Allowed: (0,
                                                inf).
=====================  =================  ====  ============================================================
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
from collections.abc import Iterator, Mapping, MutableMapping
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from .render import Pose, Renderer, tile
from .config import EnvConfig, default_env_config, env_config, flight_config, rst_table  # noqa: F401 (default_env_config: its old home)

TASKS: tuple[str, ...] = tuple(_core.TASKS)
#: The version of every environment (``FlapMAV-<Task>-v<ENV_VERSION>``); the core's
#: ``flapmav_core::env::ENV_VERSION`` says what changed with each.
ENV_VERSION: int = _core.ENV_VERSION
#: The version of ``FlapMAV-Remote-v<REMOTE_VERSION>`` (:mod:`flapmav_env.remote`), a task's
#: environment on a server: it changes when what it returns for the same task, seeds and
#: actions changes apart from the task's own version.
REMOTE_VERSION: int = 0
REMOTE_ID = f"FlapMAV-Remote-v{REMOTE_VERSION}"


def _pose(batch: Any, obs: np.ndarray, i: int) -> Pose:
    """Sub-environment ``i``'s pose for the frames: its state, and the reference where the
    observed position error puts it."""
    state = json.loads(batch.state_json(i))
    return Pose.of_state(state, np.asarray(state["position"]) - obs[i, :3])


def env_id_of(task: str) -> str:
    """The registered id of ``task``'s environment, e.g. ``"FlapMAV-Hover-v4"``."""
    return f"FlapMAV-{task}-v{ENV_VERSION}"


def flown_env_id(env_id: str, env_kwargs: Mapping[str, Any]) -> str:
    """The id of the environment a run flies: ``env_id``, or for ``FlapMAV-Remote-v0`` the
    ``task`` it flies on the server (an environment's id too)."""
    return str(env_kwargs.get("task", env_id_of("Hover"))) if env_id == REMOTE_ID else env_id


def task_of(env_id: str) -> str:
    """The task of a flapmav environment id of this version, e.g. ``"Hover"``."""
    ids = {env_id_of(task): task for task in TASKS}
    if env_id not in ids:
        raise ValueError(f"env_id = {env_id!r} is not one of {', '.join(ids)}")
    return ids[env_id]
INFO_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.INFO_FIELDS)
EPISODE_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.INFO_FIELDS if f["episode"])
STEP_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.INFO_FIELDS if not f["episode"])
INFO_KIND: dict[str, str] = {f["name"]: f["kind"] for f in _core.INFO_FIELDS}
_INFO_INDEX = {name: i for i, name in enumerate(INFO_FIELDS)}
_NUMPY_TYPE = {"float": np.float64, "bool": bool, "int": np.int64}


def observation_table() -> str:
    """The observation layout as a table: index, name, meaning and unit."""
    rows = []
    for f in _core.OBS_FIELDS:
        first, last = f["start"], f["start"] + f["len"] - 1
        rows.append((f"{first}" if first == last else f"{first}-{last}", f["name"], f["doc"], f["unit"]))
    return rst_table(("index", "name", "meaning", "unit"), rows)


def arguments_table() -> str:
    """The environment arguments as a table: name, default, unit, allowed range and meaning."""
    rows = []
    for f in EnvConfig.fields():
        default, unit = f["default"], f["unit"]
        if isinstance(default, str):
            shown = repr(default)
        elif isinstance(default, float) and unit == "rad":
            shown = f"{default:.6g} ({math.degrees(default):.6g} deg)"
        else:
            shown = str(default)
        rows.append((f["name"], shown, unit, f"{f['doc']} Allowed: {f['range']}."))
    return rst_table(("argument", "default", "unit", "meaning"), rows, wrap=60)


def action_table(actuation: str) -> str:
    """The action layout of ``actuation`` as a table: index, name, meaning, unit, and the
    commands that -1, 0 (hover) and +1 give on the default vehicle and flight config."""

    def show(x: float, unit: str) -> str:
        return f"{x:.6g} ({math.degrees(x):.6g} deg)" if unit == "rad" else f"{x:.6g}"

    batch = _core.BatchEnv(1, EnvConfig(actuation=actuation), params=None, flight=None, autoreset="disabled")
    rows = [
        (str(i), f["name"], f["doc"], f["unit"], show(f["low"], f["unit"]), show(f["hover"], f["unit"]), show(f["high"], f["unit"]))
        for i, f in enumerate(batch.action_fields())
    ]
    return rst_table(("index", "name", "meaning", "unit", "at -1", "at 0", "at +1"), rows)


def docstring_tables() -> dict[str, str]:
    """The tables of this module's docstring, made from the core's layouts and field table
    (a test holds the docstring to them)."""
    return {
        "observation_table": observation_table(),
        "impedance_table": action_table("impedance"),
        "scfm_table": action_table("scfm"),
        "arguments_table": arguments_table(),
    }


def _batch(task: str, num_envs: int, autoreset: str, params: Any, gains: Any, settings: dict[str, Any]) -> _core.BatchEnv:
    if task not in TASKS:
        raise ValueError(f"task = {task!r} is not one of {', '.join(TASKS)}")
    config = env_config(task=task, **settings)
    return _core.BatchEnv(num_envs, config, params=params, flight=flight_config(gains), autoreset=autoreset)


_PYTHON_TYPE: dict[str, Any] = {"float": float, "bool": bool, "int": int}
#: Where each field sits in a row of the info table, for a step that ended an episode
#: (True: the episode's fields too) and for one that did not.
_FIELD_INDEX = {
    ended: {name: (_INFO_INDEX[name], _PYTHON_TYPE[INFO_KIND[name]]) for name in (INFO_FIELDS if ended else STEP_FIELDS)}
    for ended in (False, True)
}


class StepInfo(MutableMapping[str, Any]):
    """One sub-environment's info for one step, as a mapping that reads its row of the
    step's info table when a key is looked up: the step fields, and the episode fields
    too if the episode ended. SB3 wants one info per sub-environment per step, and most are
    never read, so none is built until it is. Writing to it turns it into a plain dict
    inside; ``dict(info)`` is a plain dict of Python values."""

    __slots__ = ("_table", "_row", "_fields", "_data")

    def __init__(self, table: np.ndarray, row: int, ended: bool):
        self._table, self._row = table, row  # the caller's snapshot: the next step does not change it
        self._fields = _FIELD_INDEX[ended]
        self._data: dict[str, Any] | None = None

    def _value(self, name: str) -> Any:
        index, kind = self._fields[name]
        return kind(self._table[self._row, index])

    def _dict(self) -> dict[str, Any]:
        if self._data is None:
            self._data = {name: self._value(name) for name in self._fields}
        return self._data

    def __getitem__(self, key: str) -> Any:
        if self._data is not None:
            return self._data[key]
        if key not in self._fields:
            raise KeyError(key)
        return self._value(key)

    def get(self, key: str, default: Any = None) -> Any:  # without raising KeyError, which is slow
        if self._data is not None:
            return self._data.get(key, default)
        return self._value(key) if key in self._fields else default

    def __contains__(self, key: object) -> bool:
        return key in (self._fields if self._data is None else self._data)

    def __setitem__(self, key: str, value: Any) -> None:
        self._dict()[key] = value

    def __delitem__(self, key: str) -> None:
        del self._dict()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields if self._data is None else self._data)

    def __len__(self) -> int:
        return len(self._fields if self._data is None else self._data)

    def copy(self) -> dict[str, Any]:
        """A plain dict of the same entries (what ``dict.copy`` gives)."""
        return dict(self._dict())

    def __repr__(self) -> str:
        return repr(self._dict())


def step_infos(table: np.ndarray, ended: np.ndarray) -> list[StepInfo]:
    """One :class:`StepInfo` per row of an info table (n x len(INFO_FIELDS)), over a copy
    of it, with the episode fields where ``ended``."""
    snapshot = table.copy()
    return [StepInfo(snapshot, i, flag) for i, flag in enumerate(ended.tolist())]


RENDER_MODES = ("rgb_array", "human")


def _render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode = {render_mode!r} is not one of None, {', '.join(map(repr, RENDER_MODES))}")
    if render_mode == "human" and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError("render_mode = 'human' needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; use 'rgb_array'")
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


def _actions(actions: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``actions`` as a contiguous float32 array of exactly ``shape`` (no reshaping: an array
    of the right size and the wrong shape is an error, not reinterpreted)."""
    if type(actions) is not np.ndarray or actions.dtype.kind not in "fiub":
        try:
            actions = np.asarray(actions)
        except (ValueError, TypeError) as e:  # ragged, or not numbers at all
            raise ValueError(f"actions = {_short(actions)} is not an array of numbers of shape {shape} in [-1, 1] ({' '.join(str(e).split())})") from None
        if actions.dtype.kind not in "fiub":  # complex would lose its imaginary part, strings would be parsed
            raise TypeError(f"actions have dtype {actions.dtype}, expected real numbers (float32) of shape {shape} in [-1, 1]")
    a = np.ascontiguousarray(actions, dtype=np.float32)
    if a.shape != shape:
        raise ValueError(f"actions have shape {a.shape}, expected {shape}")
    return a


def _observations(obs: Any, dim: int, single: bool) -> np.ndarray:
    """Observations for a baseline controller: real, finite numbers, ``dim`` of them (one
    vehicle) or rows of ``dim`` (a batch, flat or not), as a contiguous float32 n x dim."""
    try:
        a = np.asarray(obs)
    except (ValueError, TypeError) as e:
        raise ValueError(f"obs = {_short(obs)} is not an array of numbers ({' '.join(str(e).split())})") from None
    if a.dtype.kind not in "fiub":
        raise TypeError(f"obs has dtype {a.dtype}, expected real numbers (float32)")
    if (a.size != dim) if single else (a.size == 0 or a.size % dim):
        raise ValueError(f"obs has shape {a.shape}, expected ({dim},)" if single else f"obs has shape {a.shape}, expected (n, {dim})")
    a = np.ascontiguousarray(a, dtype=np.float32).reshape(-1, dim)
    if not np.isfinite(a).all():
        raise ValueError(f"obs holds a non-finite value (at {tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])}); observations are finite")
    return a


#: The largest seed: the core seeds its generators with an unsigned 64-bit integer.
MAX_SEED = 2**64 - 1


def _seed(seed: Any, name: str = "seed") -> int:
    """A seed as a Python int in [0, MAX_SEED] (a NumPy integer too), or a clean error."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} = {_short(seed)} must be an int in [0, 2**64 - 1] or None")
    value = int(seed)
    if not 0 <= value <= MAX_SEED:
        raise ValueError(f"{name} = {value} is outside the allowed range [0, 2**64 - 1]")
    return value


#: The most vehicles one in-process vector env holds (about 1.5 kB each, with its arrays):
#: a larger batch is refused before the core tries to allocate it.
MAX_NUM_ENVS = 2**20


def _busy(env: Any, method: str) -> RuntimeError:
    """The error of a reset or step on an environment that another thread is resetting or
    stepping: the core releases the GIL while it steps, so the two would interleave on the
    same arrays. Each thread needs its own environment."""
    return RuntimeError(
        f"{type(env).__name__} is in use by another thread: {method}() was called while another thread "
        "is resetting or stepping it; use one environment per thread"
    )


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters, for an error message."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def spaces(obs_dim: int, action_dim: int) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """The observation and action spaces of one vehicle (see the module docs)."""
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(action_dim,), dtype=np.float32)
    return obs, act


_AUTORESET = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step", AutoresetMode.DISABLED: "disabled"}


def autoreset_name(mode: AutoresetMode | str) -> str:
    """The core's name of a Gymnasium autoreset mode ("next_step", "same_step", "disabled")."""
    try:
        return _AUTORESET[AutoresetMode(mode)]
    except (ValueError, TypeError):
        allowed = ", ".join(f"AutoresetMode.{m.name} ({m.value!r})" for m in AutoresetMode)
        raise ValueError(f"autoreset_mode = {_short(mode)} is not one of {allowed}") from None


def autoreset_mode(name: str) -> AutoresetMode:
    """The Gymnasium autoreset mode of one of the core's names (:func:`autoreset_name`)."""
    modes = {v: k for k, v in _AUTORESET.items()}
    if name not in modes:
        raise ValueError(f"autoreset_mode = {name!r} is not one of {', '.join(map(repr, modes))}")
    return modes[name]


class FlapMavEnv(gym.Env[np.ndarray, np.ndarray]):
    """One flapping-wing vehicle flying a task. See the module docs for spaces and reward.

    One thread at a time: a ``reset`` or ``step`` while another thread is inside one raises
    ``RuntimeError`` (the core steps with the GIL released); give each thread its own env."""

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
        self.observation_space, self.action_space = spaces(self._batch.obs_dim, self._batch.action_dim)
        self._obs = np.zeros((1, self._batch.obs_dim), dtype=np.float32)
        self._final_obs = np.zeros_like(self._obs)
        self._reward = np.zeros(1)
        self._terminated = np.zeros(1, dtype=bool)
        self._truncated = np.zeros(1, dtype=bool)
        self._info = np.zeros((1, len(INFO_FIELDS)))
        self._closed = False
        self._in_use = threading.RLock()  # one reset or step at a time (see _busy)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if self._closed:
            raise RuntimeError("reset() after close(): make a new environment")
        seed = None if seed is None else _seed(seed)
        if not self._in_use.acquire(blocking=False):
            raise _busy(self, "reset")
        try:
            super().reset(seed=seed)
            self._batch.reset([seed], self._obs)
            if self._renderer is not None:
                self._after_step()
            return self._obs[0].copy(), {}
        finally:
            self._in_use.release()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._closed:
            raise RuntimeError("step() after close(): make a new environment")
        a = _actions(action, cast(tuple[int, ...], self.action_space.shape)).reshape(1, -1)  # not the batch's: another thread may hold it
        if not self._in_use.acquire(blocking=False):
            raise _busy(self, "step")
        try:
            self._batch.step(a, self._obs, self._reward, self._terminated, self._truncated, self._info, self._final_obs, 1)
            if self._renderer is not None:
                self._after_step()
            ended = bool(self._terminated[0] or self._truncated[0])
            return self._obs[0].copy(), float(self._reward[0]), bool(self._terminated[0]), bool(self._truncated[0]), dict(StepInfo(self._info, 0, ended))
        finally:
            self._in_use.release()

    def _after_step(self) -> None:
        # The path of the frames, and the window of the "human" mode.
        assert self._renderer is not None
        self._pose = _pose(self._batch, self._obs, 0)
        self._renderer.record(self._pose)
        if self.render_mode == "human":
            self.render()

    # gymnasium 1.2 (which Ray pins) types frames as an unbound TypeVar, RenderFrame.
    def render(self) -> np.ndarray | None:  # type: ignore[override]
        """The current frame (:mod:`flapmav_env.render`) as an RGB array under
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

    def baseline_action(self, controller: str, obs: np.ndarray) -> np.ndarray:
        """The action the hand-tuned baseline ("mim" or "scfm") takes on ``obs``."""
        out = np.zeros((1, cast(tuple[int, ...], self.action_space.shape)[0]), dtype=np.float32)
        obs = _observations(obs, cast(tuple[int, ...], self.observation_space.shape)[0], single=True)
        if not self._in_use.acquire(blocking=False):
            raise _busy(self, "baseline_action")
        try:
            self._batch.baseline_actions(controller, obs, out)
        finally:
            self._in_use.release()
        return out[0]


class ArrayVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """The Gymnasium side of a batch of vehicles whose step writes into arrays: the
    observations, rewards, flags, the info table (one row per vehicle, the columns of
    ``INFO_FIELDS``) and the final observations. A subclass steps them
    (:meth:`step_arrays`); this class turns them into what :meth:`step` returns, under
    each autoreset mode. :class:`FlapMavVectorEnv` steps the Rust batch in process, and
    :class:`flapmav_env.remote.RemoteVectorEnv` a world on a server: the same arrays give
    the same returns, bit for bit."""

    def _init_arrays(self, num_envs: int, obs_dim: int, action_dim: int, autoreset_mode: AutoresetMode | str, copy: bool) -> None:
        self.num_envs, self.obs_dim, self.action_dim = num_envs, obs_dim, action_dim
        self.copy = copy
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space, self.single_action_space = spaces(obs_dim, action_dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        n, d = num_envs, obs_dim
        self._obs = np.zeros((n, d), dtype=np.float32)
        self._final_obs = np.zeros((n, d), dtype=np.float32)
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._info = np.zeros((n, len(INFO_FIELDS)))
        self._done = np.ones(n, dtype=bool)  # for NEXT_STEP: which ended on the last step
        self._in_use = threading.RLock()  # one reset or step at a time (see _busy)

    @staticmethod
    def _seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
        """Sub-environment i's seed: s + i for an int s, as ``SyncVectorEnv`` does."""
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            first = _seed(seed)
            if first + n - 1 > MAX_SEED:
                raise ValueError(f"seed = {first} is outside the allowed range [0, {MAX_SEED - n + 1}] for num_envs = {n} (sub-environment i is seeded with seed + i <= 2**64 - 1)")
            return [first + i for i in range(n)]
        if seed is None:
            return [None] * n
        if isinstance(seed, (str, bytes, Mapping)) or not hasattr(seed, "__iter__"):
            raise TypeError(f"seed = {_short(seed)} must be an int, None or a list of num_envs = {n} seeds")
        seeds = list(cast(list[Any], seed))
        if len(seeds) != n:
            raise ValueError(f"seed must be an int, None or a list of num_envs = {n} seeds, got a list of {len(seeds)}")
        return [None if s is None else _seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]

    @staticmethod
    def _reset_mask(options: dict[str, Any] | None, n: int) -> np.ndarray | None:
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"options = {_short(options)} must be None or a dict (e.g. {{'reset_mask': mask}})")
        mask = (options or {}).get("reset_mask")
        if mask is None:
            return None
        mask = np.asarray(mask)
        if mask.dtype != np.bool_ or mask.shape != (n,):
            raise ValueError(f"reset_mask must be a bool array of shape (num_envs,) = ({n},), got {mask.dtype} {mask.shape}")
        return mask

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every sub-environment (seed: an int s seeds sub-environment i with s + i, or
        one seed each), or those of ``options["reset_mask"]``."""
        raise NotImplementedError

    def step_arrays(self, actions: np.ndarray) -> None:
        """Steps the batch into the internal arrays (observations, rewards, flags, the info
        table and the final observations) and builds nothing else: the fast path under
        :meth:`step` and the SB3 adapter. The arrays are overwritten by the next step."""
        raise NotImplementedError

    def frames(self, indices: list[int] | None = None) -> list[np.ndarray]:
        """The frame of each sub-environment (of those in ``indices``); empty without a render mode."""
        return []

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._in_use.acquire(blocking=False):
            raise _busy(self, "step")
        try:
            return self._step(actions)
        finally:
            self._in_use.release()

    def _step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        stepped = ~self._done
        self.step_arrays(actions)
        ended = self._terminated | self._truncated
        any_ended = np.count_nonzero(ended) > 0
        infos: dict[str, Any] = {}
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            # NEXT_STEP: a sub-environment that ended on the last step was reset by this
            # one, and has no step info; under DISABLED every one was stepped.
            self._done = ended
            self._add_columns(infos, self._info, stepped, ended & stepped if any_ended else None)
        else:
            # SAME_STEP: an ended sub-environment was reset already; its step info moves
            # into final_info, as SyncVectorEnv does.
            self._add_columns(infos, self._info, ~ended, None)
            if any_ended:
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended):
                    final_obs[i] = self._final_obs[i].copy()
                final_info: dict[str, Any] = {}
                self._add_columns(final_info, self._info, ended, ended)
                infos.update(final_obs=final_obs, _final_obs=ended.copy(), final_info=final_info, _final_info=ended.copy())
        return self._out(self._obs), self._reward.copy(), self._terminated.copy(), self._truncated.copy(), infos

    @staticmethod
    def _add_columns(infos: dict[str, Any], info: np.ndarray, mask: np.ndarray, episode_mask: np.ndarray | None) -> None:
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
                column = columns[_INFO_INDEX[name]]
                if INFO_KIND[name] != "float":
                    column = column.astype(_NUMPY_TYPE[INFO_KIND[name]])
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

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": list(RENDER_MODES), "render_fps": _render_fps(None, EnvConfig())}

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
        if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs = {_short(num_envs)} must be an int in [1, {MAX_NUM_ENVS}]")
        if not 1 <= num_envs <= MAX_NUM_ENVS:
            raise ValueError(f"num_envs = {num_envs} is outside the allowed range [1, {MAX_NUM_ENVS}]")
        num_envs = int(num_envs)
        self.task = task
        self.threads = threads
        self._batch = _batch(task, num_envs, autoreset_name(autoreset_mode), params, gains, config)
        self._init_arrays(num_envs, self._batch.obs_dim, self._batch.action_dim, autoreset_mode, copy)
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
        if isinstance(threads, (bool, np.bool_)) or not isinstance(threads, (int, np.integer)):
            raise TypeError(f"threads = {_short(threads)} must be an int in [0, 65535] (0: all cores)")
        if not 0 <= threads <= 65535:
            raise ValueError(f"threads = {threads} is outside the allowed range [0, 65535] (0: all cores)")
        self._threads = int(threads)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if self.closed:
            raise RuntimeError("reset() after close(): make a new environment")
        seeds = self._seeds(seed, self.num_envs)
        mask = self._reset_mask(options, self.num_envs)
        if not self._in_use.acquire(blocking=False):
            raise _busy(self, "reset")
        try:
            if isinstance(seed, int):
                self._np_random_seed = seed
            if mask is None:
                self._batch.reset(seeds, self._obs)
                self._done[:] = False
            else:
                for j in np.flatnonzero(mask).tolist():
                    self._batch.reset_one(j, seeds[j], self._obs[j])
                self._done[mask] = False
            if self._renderers:
                self._after_step()
            return self._out(self._obs), {}
        finally:
            self._in_use.release()

    def step_arrays(self, actions: np.ndarray) -> None:
        if self.closed:
            raise RuntimeError("step() after close(): make a new environment")
        a = _actions(actions, (self.num_envs, self.action_dim))
        if not self._in_use.acquire(blocking=False):  # held already when called by step()
            raise _busy(self, "step")
        try:
            self._batch.step(a, self._obs, self._reward, self._terminated, self._truncated, self._info, self._final_obs, self.threads)
            if self._renderers:
                self._after_step()
        finally:
            self._in_use.release()

    def _after_step(self) -> None:
        self._poses = [_pose(self._batch, self._obs, i) for i in range(self.num_envs)]
        for renderer, pose in zip(self._renderers, self._poses):
            renderer.record(pose)
        if self.render_mode == "human":
            self.render()

    def frames(self, indices: list[int] | None = None) -> list[np.ndarray]:
        """The frame of each sub-environment (of those in ``indices``), drawn by
        :mod:`flapmav_env.render`; empty without a render mode."""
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
        """The actions the hand-tuned baseline ("mim" or "scfm") takes on ``obs`` (n x OBS_DIM)."""
        obs = _observations(obs, self.obs_dim, single=False)
        out = np.zeros((obs.shape[0], self.action_dim), dtype=np.float32)
        if not self._in_use.acquire(blocking=False):
            raise _busy(self, "baseline_actions")
        try:
            self._batch.baseline_actions(controller, obs, out)
        finally:
            self._in_use.release()
        return out


def register_envs() -> None:
    """Registers ``FlapMAV-<Task>-v<ENV_VERSION>`` for every task, and ``FlapMAV-Remote-v0``
    (a task on a server; its module is imported only when one is made), on import of flapmav_env."""
    if REMOTE_ID not in gym.registry:
        gym.register(id=REMOTE_ID, entry_point="flapmav_env.remote:RemoteEnv", vector_entry_point="flapmav_env.remote:RemoteVectorEnv")
    for task in TASKS:
        if env_id_of(task) in gym.registry:
            continue
        gym.register(
            id=env_id_of(task),
            entry_point="flapmav_env.envs:FlapMavEnv",
            vector_entry_point="flapmav_env.envs:FlapMavVectorEnv",
            kwargs={"task": task},
            disable_env_checker=False,
        )

