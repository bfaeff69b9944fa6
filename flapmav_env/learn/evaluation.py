"""Time-to-MIM: evaluations during training, against the hand-tuned MIM's level.

A learner's policy *reaches MIM's level* on a maneuver when its deterministic evaluation,
one episode per evaluation seed of the maneuver's own length, flown by
:func:`flapmav_env.study.evaluation.score` (the code of ``flapmav evaluate``), has

- a mean RMS tracking error no larger than MIM's on the same seeds,
- a mean episode energy (MODEL.md §4) no larger than MIM's, and
- no episode that lost control.

MIM's level is computed here, by flying MIM (:func:`flapmav_env.study.evaluation.baseline_agent`)
over the same seeds; nothing is typed in. *Time-to-MIM* is the wall time, counted from the
start of the process, at the end of the first evaluation that reaches the level; the
steps are the environment steps trained by then. The clock includes the evaluations.

:class:`Evaluator` keeps the curve (one :data:`CURVE_COLUMNS` row per evaluation) that
``flapmav train`` writes to ``evaluations.csv`` and the training benchmark reads.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..envs import task_of
from ..study.evaluation import Agent, baseline_agent, score

__all__ = ["CURVE_COLUMNS", "Evaluator", "Level", "PROCESS_START", "eval_task", "mim_level", "reaches"]


def _process_start() -> float:
    """When this process started (Unix time): from Linux's process table, to the clock
    tick (10 ms); elsewhere, when this module was first imported."""
    try:
        with open("/proc/self/stat") as fh:
            ticks = int(fh.read().rsplit(")", 1)[1].split()[19])  # start time, ticks after boot
        since_start = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
        return time.time() - since_start
    except (OSError, ValueError, IndexError, AttributeError):
        return time.time()


#: The wall clock's zero: the start of the process (the interpreter's start and every
#: import count).
PROCESS_START = _process_start()

#: The columns of a run's ``evaluations.csv``.
CURVE_COLUMNS = (
    "steps",
    "wall_s",
    "train_s",
    "eval_s",
    "rms_error_m",
    "energy_J",
    "lost_control_rate",
    "mim_rms_error_m",
    "mim_energy_J",
    "reached",
)


@dataclass(frozen=True)
class Level:
    """MIM's mean RMS error and energy on ``task`` over ``seeds``."""

    task: str
    seeds: tuple[int, ...]
    rms_error_m: float
    energy_J: float


def eval_task(env_id: str, task: str = "") -> str:
    """The maneuver an evaluation flies: ``task`` if given, else the training task, or
    Hover for the per-episode random paths (which have no maneuver of their own)."""
    from .. import _core

    task = task or task_of(env_id)
    random = {t["name"] for t in _core.TASK_TABLE if t["random"]}
    return "Hover" if task in random else task


def mim_level(task: str, seeds: Sequence[int]) -> Level:
    """MIM's level on ``task``, flown now over ``seeds``."""
    row = score(baseline_agent("mim"), task, seeds)
    return Level(task, tuple(seeds), row["rms_error_m"], row["energy_J"])


def reaches(row: dict[str, Any], level: Level) -> bool:
    """Whether an evaluation ``row`` (of :func:`~flapmav_env.study.evaluation.score`)
    reaches ``level`` (see the module docs)."""
    return bool(
        row["lost_control_rate"] == 0.0
        and row["rms_error_m"] <= level.rms_error_m
        and row["energy_J"] <= level.energy_J
    )


@dataclass
class Evaluator:
    """Scores a policy during training against MIM's level, and keeps the curve.

    ``env_kwargs`` are the settings that give observations and actions their meaning
    (actuation, ``cycles_per_step``, ...); ``act_of()`` returns the policy's act(obs) at
    the moment of the call (deterministic, with the current observation normalisation)."""

    level: Level
    env_kwargs: dict[str, Any]
    rows: list[dict[str, Any]] = field(default_factory=list)
    eval_s: float = 0.0

    @property
    def reached(self) -> dict[str, Any] | None:
        """The first row that reached MIM's level, if any."""
        return next((r for r in self.rows if r["reached"]), None)

    def __call__(self, steps: int, act_of: Callable[[], Callable[[np.ndarray], np.ndarray]]) -> dict[str, Any]:
        t0 = time.time()
        act = act_of()
        row = score(Agent("learner", self.env_kwargs, lambda env: act), self.level.task, self.level.seeds)
        self.eval_s += time.time() - t0
        wall = time.time() - PROCESS_START
        out = {
            "steps": int(steps),
            "wall_s": wall,
            "train_s": wall - self.eval_s,
            "eval_s": self.eval_s,
            "rms_error_m": row["rms_error_m"],
            "energy_J": row["energy_J"],
            "lost_control_rate": row["lost_control_rate"],
            "mim_rms_error_m": self.level.rms_error_m,
            "mim_energy_J": self.level.energy_J,
            "reached": reaches(row, self.level),
        }
        self.rows.append(out)
        return out
