"""The step protocol: the arrays a step of n vehicles writes (:class:`StepBuffers`), and the
per-vehicle view of its info table (:class:`StepInfo`).

Every environment that flies the core's batch speaks it. The in-process environments
(:class:`flapmav_env.envs.FlapMavEnv`, :class:`flapmav_env.envs.FlapMavVectorEnv`) have
the core step into their buffers. The remote vector env
(:class:`flapmav_env.serving.remote.RemoteVectorEnv`) unpacks a server's answer into them.
The server (:mod:`flapmav_env.serving.server`) packs them into its answers, and the SB3
adapter (:class:`flapmav_env.envs.sb3.FlapMavVecEnv`) reads them. What
:meth:`ArrayVectorEnv.step <flapmav_env.envs.ArrayVectorEnv.step>` returns is made from
them alone, so the same buffers give the same returns, bit for bit, wherever the vehicles
flew.

The info table has one row per vehicle and one column per field of the core's
``INFO_FIELDS`` (:data:`INFO_FIELDS` here, in that order), every value a float64: flags are
0 or 1 and counts are whole numbers. The episode fields (:data:`EPISODE_FIELDS`) are set
on the step that ends an episode and are 0 otherwise.
"""

from __future__ import annotations

from collections.abc import Iterator, MutableMapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _core

#: The info fields, in the order of the info table's columns.
INFO_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.INFO_FIELDS)
#: The fields that describe a whole episode (set on the step that ends it).
EPISODE_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.INFO_FIELDS if f["episode"])
#: The fields of every step.
STEP_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.INFO_FIELDS if not f["episode"])
#: Each field's type: "float", "bool" or "int".
INFO_KIND: dict[str, str] = {f["name"]: f["kind"] for f in _core.INFO_FIELDS}
#: Each field's column in the info table.
INFO_COLUMN: dict[str, int] = {name: i for i, name in enumerate(INFO_FIELDS)}
#: The NumPy type of each kind, for a column of the info table.
NUMPY_TYPE: dict[str, Any] = {"float": np.float64, "bool": bool, "int": np.int64}
_PYTHON_TYPE: dict[str, Any] = {"float": float, "bool": bool, "int": int}


@dataclass(frozen=True, eq=False)
class StepBuffers:
    """The arrays one step of ``n`` vehicles writes, allocated once and overwritten by
    every step (copy what must outlive the next one).

    - ``obs`` (n x obs_dim, float32): the observations after the step; after an autoreset,
      the next episode's first.
    - ``final_obs`` (n x obs_dim, float32): the last observation of an episode that ended
      on this step, where the autoreset replaced it in ``obs``.
    - ``reward`` (n, float64), ``terminated`` and ``truncated`` (n, bool).
    - ``info`` (n x len(INFO_FIELDS), float64): the info table (see the module docs).
    """

    obs: np.ndarray
    final_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: np.ndarray

    @classmethod
    def zeros(cls, n: int, obs_dim: int) -> StepBuffers:
        """Buffers for ``n`` vehicles of ``obs_dim`` observations, all zero."""
        return cls(
            obs=np.zeros((n, obs_dim), dtype=np.float32),
            final_obs=np.zeros((n, obs_dim), dtype=np.float32),
            reward=np.zeros(n),
            terminated=np.zeros(n, dtype=bool),
            truncated=np.zeros(n, dtype=bool),
            info=np.zeros((n, len(INFO_FIELDS))),
        )

    def start(self) -> None:
        """The buffers of the step that starts a sequence (dm_env's first step): the reset
        observations, no reward, no flags, an empty info table, and ``final_obs`` = ``obs``."""
        self.reward[:], self.terminated[:], self.truncated[:], self.info[:] = 0.0, False, False, 0.0
        self.final_obs[:] = self.obs

    def ended(self) -> np.ndarray:
        """Which vehicles' episodes ended on this step (terminated or truncated)."""
        return self.terminated | self.truncated

    def step_info(self, row: int) -> dict[str, Any]:
        """Vehicle ``row``'s info as a plain dict: the step fields, and the episode fields
        too if its episode ended on this step."""
        ended = bool(self.terminated[row] or self.truncated[row])
        return dict(StepInfo(self.info, row, ended))

    def column(self, name: str) -> np.ndarray:
        """The info table's column ``name`` as an array of its kind (float64, bool or int64)."""
        return self.info[:, INFO_COLUMN[name]].astype(NUMPY_TYPE[INFO_KIND[name]])


#: Where each field sits in a row of the info table, for a step that ended an episode
#: (True: the episode's fields too) and for one that did not.
_FIELD_INDEX = {
    ended: {
        name: (INFO_COLUMN[name], _PYTHON_TYPE[INFO_KIND[name]]) for name in (INFO_FIELDS if ended else STEP_FIELDS)
    }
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
