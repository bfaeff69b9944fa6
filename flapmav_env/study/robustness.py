"""The learned policies against the hand-tuned controllers under model error (``flapmav
robustness``), as data.

Every agent of :mod:`flapmav_env.study.evaluation` (the baselines of :func:`baseline_agents`
and the learned policies of :func:`policy_folders`) is scored with
:func:`flapmav_env.study.evaluation.score` on the maneuver tasks, on the nominal vehicle and
under each error of a grid, one error at a time; then under joint random draws of the model.

**The grid** (:data:`ERRORS`, the one table of the errors, each a row :class:`Error`):

- body mass ``m_body``, wing pitch damping ``b_psi`` and the spring's true stiffness over the
  commanded one ``k_rot_gain``: a :class:`~flapmav_env.envs.config.Params` field scaled
  relative to its value on the agent's vehicle (its own ``params`` where it has some, else
  the core's default), through the environment's ``randomize`` with both ends of the range
  at the value (``{"m_body": [1.2, 1.2]}``: a fixed model error), merged with any the agent
  has;
- observation delay ``obs_delay_steps`` (the agent sees the observation of k steps before)
  and actuation delay ``action_delay_steps`` (the command applied is that of k steps before):
  an :class:`~flapmav_env.envs.config.EnvConfig` field set absolutely, in steps; a step is
  ``cycles_per_step`` stroke cycles, one cycle (40 ms at the nominal 25 Hz,
  :data:`STEP_MS`, computed from the defaults) for every agent of the study;
- position noise ``noise_position_m`` (white, per step and axis, m), with the velocity noise
  ``noise_velocity_mps`` in proportion (:data:`VELOCITY_NOISE_PER_POSITION`: 2.5 per second,
  as the initial state's spreads are, 0.05 m/s to 0.02 m): a position fix and the velocity
  estimated from it. The attitude and rate sensors (the IMU) are left exact, and so are the
  biases: the grid asks what a worse position fix does.

What a params error means: the vehicle flies the erred model while the controllers and the
action scaling keep the nominal one (MIM holds the nominal trim ``k_op``, and a learned
policy's zero action commands the nominal hover), as a real vehicle's would not know its
own error. It is not an environment built on the erred ``params``: that re-trims everything
for the vehicle it is given, and absorbs a ``k_rot_gain`` error altogether wherever the
commands stay within the stiffness limits (its ``k_op`` is the nominal one over the gain).
A point that flies as the nominal one all the same (every episode's energy and error to
within :data:`AS_NOMINAL_RTOL`) is flagged in the rows (``as_nominal``) and in the markdown.

Every grid shares one nominal point (×1, 0 delay, no noise), flown once: :data:`NOMINAL`,
the plain :func:`~flapmav_env.study.evaluation.score`.

**The joint draws** (:data:`JOINT`): the environment's ``randomize`` setting draws every
listed parameter, per episode and vehicle, uniformly within ±its spread about the vehicle's
value; each episode seed draws its own vehicle (the same one for every agent, as it draws the
same initial state), and the controllers keep the nominal trim.

**The rows** (:func:`aggregate`, ``COLUMNS``): per maneuver, agent and error point, the
tracking RMS error, the energy and the mean power, with their 95 % bootstrap intervals
(:func:`flapmav_env.study.stats.bootstrap_ci`), over the **training seeds** for a learned
policy (each policy's value the mean over its episodes) and over the **episode seeds** for a
baseline, as :mod:`flapmav_env.study.aggregate` has them; and the lost-control rate over every
episode. An episode that loses control ends early: its error, energy and power are not
comparable, so those figures are over the episodes that kept control only (of a learned
policy, the policies that kept control in at least one). Where none did the figure is
undefined, and its cell says :data:`LOST` (``"lost"``): no NaN reaches a table.

**The saving** (:func:`savings`, ``SAVING_COLUMNS``): 1 - E_MIM / E_SCFM of the hand-tuned
pair, per maneuver and error point, over the episode seeds that both kept control on (the
same initial state and vehicle for both), with the interval of
:func:`flapmav_env.study.stats.bootstrap_ratio`; and of every learned pair of
:func:`flapmav_env.study.aggregate.pairs`, over their training seeds.

**Over the maneuvers** (:func:`summary`, ``SUMMARY_COLUMNS``): per agent and error point, the
geometric mean over the maneuvers of the RMS error and of the energy (scale-free: an error
that doubles every maneuver's figure doubles it): the mean, with its interval, of those of
each training seed (its policy's geometric mean of its per-maneuver means) or of each episode
seed (that seed's episodes, one per maneuver, all kept under control). An agent that does not
fly every maneuver (a specialist) is left out of it.

The runs are flown one after another: a learned policy scored in another thread gives other
last bits (torch's arithmetic there is another's).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs import FlapMavVectorEnv
from .aggregate import pairs
from .evaluation import EVAL_SEEDS, MANEUVER_TASKS, Agent, baseline_agents, learned_agents, policy_folders, score
from .stats import bootstrap_ci, bootstrap_ratio

#: What an error sets: a Params field, scaled; or EnvConfig fields, set.
PARAMS = "params"
ENV = "env"
#: The cell of an undefined figure: every episode (or every policy) lost control.
LOST = "lost"

#: One step of the environment at its defaults (ms): ``cycles_per_step`` stroke cycles.
STEP_MS = 1e3 * _core.EnvConfig().cycles_per_step * 2 * math.pi / _core.Params().stroke_omega
#: The velocity noise per unit of position noise (1/s): as the initial state's spreads are
#: (the environment's defaults, 0.05 m/s to 0.02 m).
VELOCITY_NOISE_PER_POSITION = _core.EnvConfig().init_velocity_mps / _core.EnvConfig().init_position_m


@dataclass(frozen=True)
class Error:
    """One error parameter of the grid: its ``name``; the ``field`` it sets (of
    ``Params`` for ``target`` = :data:`PARAMS`, scaled: the value times the vehicle's own,
    through ``randomize``; of ``EnvConfig`` for :data:`ENV`, set to the value), and ``also``
    the EnvConfig fields set
    in proportion, (field, ratio); its ``values`` (the nominal point is not one: every grid
    shares it); its ``unit`` (``"×"``, ``"steps"`` or ``"m"``) and the plot's ``label``."""

    name: str
    target: str
    field: str
    values: tuple[float, ...]
    unit: str
    label: str
    also: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.target not in (PARAMS, ENV):
            raise ValueError(f"{self.name}: target = {self.target!r} is not one of {PARAMS!r}, {ENV!r}")
        if self.target == PARAMS and (self.unit != "×" or self.also):
            raise ValueError(f"{self.name}: a params error scales one field (unit '×', nothing set alongside)")
        if not self.values:
            raise ValueError(f"{self.name}: at least one value is needed")
        for v in self.values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{self.name} = {v!r} is not a number")
            if self.unit == "steps":
                # (the core bounds them above: check() asks it)
                ok, allowed = float(v).is_integer() and v >= 1, "whole numbers from 1 (steps)"
            elif self.unit == "×":
                ok, allowed = math.isfinite(v) and v > 0, "(0, inf) (times the nominal value)"
            else:
                ok, allowed = math.isfinite(v) and v > 0, f"(0, inf) {self.unit}"
            if not ok:
                raise ValueError(f"{self.name} = {v:g} is outside the allowed range {allowed}")
            if v == self.nominal:
                raise ValueError(f"{self.name} = {v:g} is the nominal point, which every grid shares: leave it out")
        if len(set(self.values)) != len(self.values):
            raise ValueError(f"{self.name}: the values {', '.join(f'{v:g}' for v in self.values)} repeat")

    @property
    def nominal(self) -> float:
        """The value of no error: ×1, or 0 (no delay, no noise)."""
        return 1.0 if self.target == PARAMS else 0.0

    def settings(self, value: float) -> dict[str, Any]:
        """The EnvConfig fields that ``value`` sets (an :data:`ENV` error)."""
        if self.unit == "steps":
            return {self.field: int(value)}
        return {self.field: float(value), **{f: float(value) * r for f, r in self.also}}

    def kwargs(self, value: float, env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The environment settings of an agent whose own are ``env_kwargs``, under this error
        at ``value``: a params error as a range of one factor in its ``randomize``."""
        own = dict(env_kwargs or {})
        if self.target == ENV:
            return {**own, **self.settings(value)}
        return {**own, "randomize": {**(own.get("randomize") or {}), self.field: [float(value), float(value)]}}

    def axis(self, value: float) -> float:
        """Where ``value`` lies on the plot's axis: ×, ms of delay, mm of noise."""
        return value * {"×": 1.0, "steps": STEP_MS, "m": 1e3}.get(self.unit, 1.0)

    def short(self, value: float) -> str:
        """The point's name in a table's first column: ``mass ×0.8``, ``obs delay 40 ms``."""
        name = self.name.replace("_", " ")
        if self.unit == "×":
            return f"{name} ×{value:g}"
        unit = {"steps": "ms", "m": "mm"}.get(self.unit, self.unit)
        return f"{name} {self.axis(value):g} {unit}"

    def text(self, value: float) -> str:
        """``value`` as the tables write it."""
        if self.unit == "×":
            return f"×{value:g}"
        if self.unit == "steps":
            n = int(value)
            return f"{n} step{'s' if n != 1 else ''} ({n * STEP_MS:.0f} ms)"
        alongside = ", ".join(f"{f} {value * r:g}" for f, r in self.also)
        return f"{self.field} {value:g} {self.unit}" + (f" ({alongside})" if alongside else "")


#: The grid of single-parameter errors: the one table every list, table and plot derives from.
ERRORS: tuple[Error, ...] = (
    Error("mass", PARAMS, "m_body", (0.8, 0.9, 1.1, 1.2), "×", "body mass m_body (× nominal)"),
    Error("spring", PARAMS, "k_rot_gain", (0.8, 0.9, 1.1, 1.2), "×", "spring stiffness, true / commanded (k_rot_gain)"),
    Error("pitch_damping", PARAMS, "b_psi", (0.5, 0.71, 1.41, 2.0), "×", "wing pitch damping b_psi (× nominal)"),
    Error("obs_delay", ENV, "obs_delay_steps", (1, 2), "steps", "observation delay (ms)"),
    Error("action_delay", ENV, "action_delay_steps", (1,), "steps", "actuation delay (ms)"),
    Error(
        "position_noise",
        ENV,
        "noise_position_m",
        (0.005, 0.02),
        "m",
        f"position noise σ (mm; velocity noise {VELOCITY_NOISE_PER_POSITION:g} σ per s)",
        (("noise_velocity_mps", VELOCITY_NOISE_PER_POSITION),),
    ),
)

#: The joint draws' relative spreads ({Params field: s}: uniform in ×(1 - s, 1 + s)).
JOINT: dict[str, float] = {
    "m_body": 0.1,
    "k_rot_gain": 0.1,
    "b_psi": 0.3,
    "j_psi": 0.1,
    "b_v": 0.3,
    "c_rot": 0.1,
    "u0": 0.1,
    "h0": 0.1,
}

#: The names of the two points that are not on a grid: the nominal vehicle and the joint draws.
NOMINAL = "nominal"
JOINT_NAME = "joint"

#: The episode seeds by default: as many as asked, from the evaluation's first.
FIRST_SEED = EVAL_SEEDS[0]


def episode_seeds(n: int, first: int = FIRST_SEED) -> list[int]:
    """``n`` episode seeds from ``first``."""
    if n < 1:
        raise ValueError(f"episodes = {n} is below 1")
    return list(range(first, first + n))


def errors_named(names: Sequence[str]) -> tuple[Error, ...]:
    """The rows of :data:`ERRORS` named ``names``, in the table's order."""
    known = [e.name for e in ERRORS]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"errors = {' '.join(unknown)} is not among {', '.join(known)}")
    return tuple(e for e in ERRORS if e.name in names)


def joint_text(spreads: Mapping[str, float]) -> str:
    """The joint draws as the tables write them."""
    return "randomize " + ", ".join(f"{k} ±{v:.0%}" for k, v in spreads.items())


@dataclass(frozen=True)
class Point:
    """One point of the study: the error's name and value (None for the nominal point and
    the joint draws), its text, and how it sets an agent's environment."""

    error: str
    value: float | None
    setting: str
    label: str
    kwargs: Callable[[Mapping[str, Any]], dict[str, Any]]
    joint: bool = False


def _erred(error: Error, value: float, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    return error.kwargs(value, env_kwargs)


def points(errors: Sequence[Error] = ERRORS, joint: Mapping[str, float] | None = JOINT) -> list[Point]:
    """The nominal point, then each error's values, then the joint draws (unless ``joint``
    is None or empty)."""
    out = [Point(NOMINAL, None, NOMINAL, NOMINAL, dict)]
    for e in errors:
        for v in e.values:
            out.append(Point(e.name, v, e.text(v), e.short(v), functools.partial(_erred, e, v)))
    if joint:
        spreads = dict(joint)

        def draws(kw: Mapping[str, Any]) -> dict[str, Any]:
            return {**kw, "randomize": {**(kw.get("randomize") or {}), **spreads}}

        out.append(Point(JOINT_NAME, None, joint_text(spreads), "joint draws", draws, joint=True))
    return out


def check(errors: Sequence[Error], joint: Mapping[str, float] | None = None) -> None:
    """That the environment accepts every point (a Params value out of its range, a field
    the core does not randomise, a delay beyond the core's), before any flight: one vehicle
    of each is built; the error names the point."""
    for p in points(errors, joint):
        try:
            FlapMavVectorEnv("Hover", 1, **p.kwargs({})).close()
        except (ValueError, TypeError) as err:
            raise ValueError(f"{p.error} {p.setting}: {' '.join(str(err).split())}") from None


def score_at(agent: Agent, point: Point, task: str, seeds: Sequence[int]) -> dict[str, Any]:
    """:func:`~flapmav_env.study.evaluation.score` of ``agent`` under ``point``, with the
    point's ``error``, ``value`` and ``setting``."""
    moved = dataclasses.replace(agent, env_kwargs=point.kwargs(agent.env_kwargs))
    row = score(moved, task, seeds)
    return {"error": point.error, "value": point.value, "setting": point.setting, "label": point.label, **row}


@dataclass
class RobustnessStudy:
    """The study's result: every run (the rows of ``score``, with the point), and the tables
    made from them (``COLUMNS``, ``SAVING_COLUMNS``, ``SUMMARY_COLUMNS``)."""

    runs: list[dict[str, Any]]
    rows: list[dict[str, Any]]
    savings: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    tasks: tuple[str, ...]
    seeds: list[int]
    joint_seeds: list[int]
    errors: tuple[Error, ...]
    joint: dict[str, float]


def load_agents(policies: Sequence[Path] = (), progress: bool = True) -> list[Agent]:
    """The baselines, then the learned policies of ``policies`` (each a policy, a group or a
    study: :func:`~flapmav_env.study.evaluation.policy_folders`)."""
    from tqdm import tqdm

    folders = [p for path in policies for p in policy_folders(Path(path))]
    loading = learned_agents(folders)
    learned = list(tqdm(loading, total=len(folders), desc="load", unit="policy", disable=not progress or not folders))
    return baseline_agents() + learned


def study(
    policies: Sequence[Path] = (),
    tasks: Sequence[str] = MANEUVER_TASKS,
    seeds: Sequence[int] = tuple(episode_seeds(10)),
    joint_seeds: Sequence[int] = tuple(episode_seeds(100)),
    *,
    errors: Sequence[Error] = ERRORS,
    joint: Mapping[str, float] | None = JOINT,
    agents: Sequence[Agent] | None = None,
    progress: bool = True,
) -> RobustnessStudy:
    """Scores the agents (``agents``, or the baselines and the policies of ``policies``) on
    ``tasks`` at every point of :func:`points`: over ``seeds`` at the nominal point and the
    grid's, over ``joint_seeds`` under the joint draws (none if it is empty)."""
    from tqdm import tqdm

    unknown = [t for t in tasks if t not in MANEUVER_TASKS]
    if unknown:
        raise ValueError(f"tasks = {' '.join(unknown)} is not among the maneuvers {', '.join(MANEUVER_TASKS)}")
    if not seeds:
        raise ValueError("seeds: at least one episode seed is needed")
    spreads = dict(joint or {}) if joint_seeds else {}
    check(errors, spreads)
    agents = list(agents) if agents is not None else load_agents(policies, progress)
    grid = points(errors, spreads)
    jobs = [(p, t, a) for p in grid for t in tasks for a in agents if a.flies(t)]
    runs = []
    for p, t, a in tqdm(jobs, desc="robustness", unit="run", disable=not progress):
        runs.append(score_at(a, p, t, joint_seeds if p.joint else seeds))
    return RobustnessStudy(
        runs,
        aggregate(runs),
        savings(runs),
        summary(runs),
        tuple(tasks),
        list(seeds),
        list(joint_seeds) if spreads else [],
        tuple(errors),
        spreads,
    )


COLUMNS: tuple[str, ...] = (
    "maneuver",
    "agent",
    "error",
    "value",
    "setting",
    "training_seeds",
    "seeds",
    "kept_control",
    "rms_error_m",
    "rms_ci_low_m",
    "rms_ci_high_m",
    "energy_J",
    "energy_ci_low_J",
    "energy_ci_high_J",
    "mean_power_W",
    "lost_control_rate",
    "as_nominal",
)

#: Two runs fly alike where every episode's energy and RMS error agree to within this
#: (relative) and they lost control in the same episodes (a trim found anew by its root find
#: differs from the nominal one in its last bits only).
AS_NOMINAL_RTOL = 1e-6


def _alike(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    return (
        a["seeds"] == b["seeds"]
        and a["lost_per_seed"] == b["lost_per_seed"]
        and all(
            np.allclose(a[k], b[k], rtol=AS_NOMINAL_RTOL, atol=0.0) for k in ("energy_per_seed_J", "rms_per_seed_m")
        )
    )


def _as_nominal(runs: Sequence[Mapping[str, Any]]) -> dict[tuple[Any, ...], bool]:
    """Per (maneuver, agent, error, value): whether every run of it flew as the nominal
    point's run of its agent (and training seed) did, episode by episode (:func:`_alike`)."""
    nominal = {(r["maneuver"], r["agent"], r["training_seed"]): r for r in runs if r["error"] == NOMINAL}
    out: dict[tuple[Any, ...], bool] = {}
    for r in runs:
        key = (r["maneuver"], r["agent"], r["error"], r["value"])
        n = nominal.get((r["maneuver"], r["agent"], r["training_seed"]))
        out[key] = out.get(key, True) and n is not None and _alike(r, n)
    return out


def _kept(run: Mapping[str, Any], key: str) -> list[float]:
    """A run's per-episode ``key`` (``energy_per_seed_J``, ``rms_per_seed_m``) over the
    episodes that kept control."""
    return [x for x, lost in zip(run[key], run["lost_per_seed"]) if not lost]


def _duration_s(task: str) -> float:
    """The length of an episode of ``task`` that kept control (it runs to the end)."""
    return float(next(t["duration_s"] for t in _core.TASK_TABLE if t["name"] == task))


def _sample(runs: Sequence[Mapping[str, Any]], key: str) -> list[float]:
    """What an interval is over: per training seed, its policy's mean over the episodes that
    kept control (a policy that kept none gives none); for a baseline, every such episode."""
    if runs[0]["training_seed"] is None:
        return [x for r in runs for x in _kept(r, key)]
    return [float(np.mean(k)) for k in (_kept(r, key) for r in runs) if k]


def _with_ci(values: Sequence[float], name: str, unit: str) -> dict[str, Any]:
    if not values:
        return {f"{name}": LOST, f"{name}_ci_low_{unit}": LOST, f"{name}_ci_high_{unit}": LOST}
    low, high = bootstrap_ci(values)
    return {name: float(np.mean(values)), f"{name}_ci_low_{unit}": low, f"{name}_ci_high_{unit}": high}


def _groups(runs: Sequence[Mapping[str, Any]], *keys: str) -> dict[tuple[Any, ...], list[Mapping[str, Any]]]:
    out: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for r in runs:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def aggregate(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row (``COLUMNS``) per maneuver, agent and point of ``runs``, in their order (see
    the module docs)."""
    out = []
    as_nominal = _as_nominal(runs)
    for (maneuver, agent, error, value), rs in _groups(runs, "maneuver", "agent", "error", "value").items():
        learned = rs[0]["training_seed"] is not None
        episodes = sum(r["seeds"] for r in rs)
        lost = sum(sum(map(bool, r["lost_per_seed"])) for r in rs)
        rms = _with_ci(_sample(rs, "rms_per_seed_m"), "rms_error_m", "m")
        energy = _with_ci(_sample(rs, "energy_per_seed_J"), "energy_J", "J")
        row = {
            "maneuver": maneuver,
            "agent": agent,
            "error": error,
            "value": value,
            "setting": rs[0]["setting"],
            "label": rs[0]["label"],
            "training_seeds": len(rs) if learned else 0,
            "seeds": rs[0]["seeds"],
            "kept_control": episodes - lost,
            "rms_error_m": rms["rms_error_m"],
            "rms_ci_low_m": rms["rms_error_m_ci_low_m"],
            "rms_ci_high_m": rms["rms_error_m_ci_high_m"],
            "energy_J": energy["energy_J"],
            "energy_ci_low_J": energy["energy_J_ci_low_J"],
            "energy_ci_high_J": energy["energy_J_ci_high_J"],
            "mean_power_W": LOST if energy["energy_J"] == LOST else energy["energy_J"] / _duration_s(maneuver),
            "lost_control_rate": lost / episodes,
            "as_nominal": error != NOMINAL and as_nominal[maneuver, agent, error, value],
        }
        out.append(row)
    return out


SAVING_COLUMNS: tuple[str, ...] = (
    "maneuver",
    "error",
    "value",
    "setting",
    "mim",
    "scfm",
    "compared",
    "energy_mim_J",
    "energy_scfm_J",
    "saving",
    "saving_ci_low",
    "saving_ci_high",
)

#: The hand-tuned pair whose saving every table gives.
HAND_TUNED_PAIR = ("MIM", "SCFM")


def _saving_cells(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    if not a or not b:
        return dict.fromkeys(("energy_mim_J", "energy_scfm_J", "saving", "saving_ci_low", "saving_ci_high"), LOST)
    ratio, low, high = bootstrap_ratio(a, b)
    return {
        "energy_mim_J": float(np.mean(a)),
        "energy_scfm_J": float(np.mean(b)),
        "saving": 1.0 - ratio,
        "saving_ci_low": 1.0 - high,
        "saving_ci_high": 1.0 - low,
    }


def savings(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The saving 1 - E_MIM / E_SCFM (``SAVING_COLUMNS``) per maneuver and point, of the
    hand-tuned pair over the episode seeds both kept control on, and of every learned pair
    over their training seeds (see the module docs)."""
    by = _groups(runs, "maneuver", "error", "value", "agent")
    names = list(dict.fromkeys(r["agent"] for r in runs))
    wanted = ([HAND_TUNED_PAIR] if set(HAND_TUNED_PAIR) <= set(names) else []) + pairs([{"agent": n} for n in names])
    out = []
    for maneuver, error, value in dict.fromkeys((r["maneuver"], r["error"], r["value"]) for r in runs):
        for mim, scfm in wanted:
            a, b = by.get((maneuver, error, value, mim)), by.get((maneuver, error, value, scfm))
            if a is None or b is None:
                continue
            if a[0]["training_seed"] is None:
                (ra,), (rb,) = a, b
                both = [i for i, (x, y) in enumerate(zip(ra["lost_per_seed"], rb["lost_per_seed"])) if not (x or y)]
                ea = [ra["energy_per_seed_J"][i] for i in both]
                eb = [rb["energy_per_seed_J"][i] for i in both]
                compared = len(both)
            else:
                ea, eb = _sample(a, "energy_per_seed_J"), _sample(b, "energy_per_seed_J")
                compared = min(len(ea), len(eb))
            row = {
                "maneuver": maneuver,
                "error": error,
                "value": value,
                "setting": a[0]["setting"],
                "label": a[0]["label"],
                "mim": mim,
                "scfm": scfm,
                "compared": compared,
            }
            row.update(_saving_cells(ea, eb))
            out.append(row)
    return out


SUMMARY_COLUMNS: tuple[str, ...] = (
    "agent",
    "error",
    "value",
    "setting",
    "maneuvers",
    "training_seeds",
    "rms_gmean_m",
    "rms_ci_low_m",
    "rms_ci_high_m",
    "energy_gmean_J",
    "energy_ci_low_J",
    "energy_ci_high_J",
    "lost_control_rate",
    "lost_on",
)


def _gmean(values: Sequence[float]) -> float:
    return float(np.exp(np.mean(np.log(values))))


def summary(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per agent and point, the geometric means over the maneuvers (``SUMMARY_COLUMNS``; see
    the module docs) of the agents that fly every maneuver of ``runs``."""
    maneuvers = list(dict.fromkeys(r["maneuver"] for r in runs))
    out = []
    for (agent, error, value), rs in _groups(runs, "agent", "error", "value").items():
        if {r["maneuver"] for r in rs} != set(maneuvers):
            continue
        learned = rs[0]["training_seed"] is not None
        # The units the interval is over: a policy (training seed), or an episode seed.
        units: dict[Any, list[Mapping[str, Any]]] = {}
        for r in rs:
            units.setdefault(r["training_seed"], []).append(r)
        cells: dict[str, Any] = {}
        for quantity, key, unit in (("rms", "rms_per_seed_m", "m"), ("energy", "energy_per_seed_J", "J")):
            sample = []
            if learned:
                for mine in units.values():
                    means = [_kept(r, key) for r in mine]
                    if all(means):
                        sample.append(_gmean([float(np.mean(m)) for m in means]))
            else:
                for i in range(rs[0]["seeds"]):
                    if not any(r["lost_per_seed"][i] for r in rs):
                        sample.append(_gmean([r[key][i] for r in rs]))
            names = (f"{quantity}_gmean_{unit}", f"{quantity}_ci_low_{unit}", f"{quantity}_ci_high_{unit}")
            if sample:
                cells |= dict(zip(names, (float(np.mean(sample)), *bootstrap_ci(sample))))
            else:
                cells |= dict.fromkeys(names, LOST)
        episodes = sum(r["seeds"] for r in rs)
        lost = sum(sum(map(bool, r["lost_per_seed"])) for r in rs)
        every = [m for m in maneuvers if all(all(r["lost_per_seed"]) for r in rs if r["maneuver"] == m)]
        out.append(
            {
                "agent": agent,
                "error": error,
                "value": value,
                "setting": rs[0]["setting"],
                "label": rs[0]["label"],
                "maneuvers": len(maneuvers),
                "training_seeds": len(units) if learned else 0,
                **cells,
                "lost_control_rate": lost / episodes,
                "lost_on": " ".join(every),
            }
        )
    return out


def _interval(mean: Any, low: Any, high: Any, scale: float, digits: int) -> str:
    if mean == LOST:
        return LOST
    return f"{mean * scale:.{digits}f} [{low * scale:.{digits}f}, {high * scale:.{digits}f}]"


def _lost(rate: float) -> str:
    return f" ({rate:.0%} lost)" if rate > 0 else ""


def _maneuver_cell(r: Mapping[str, Any]) -> str:
    """A maneuver's cell: the RMS error with its interval, the energy, and the share lost."""
    if r["rms_error_m"] == LOST:
        return LOST
    rms = _interval(r["rms_error_m"], r["rms_ci_low_m"], r["rms_ci_high_m"], 100.0, 2)
    return f"{rms} · {r['energy_J']:.3f}" + _lost(r["lost_control_rate"])


def _summary_cell(r: Mapping[str, Any], key: str, low: str, high: str, scale: float, digits: int) -> str:
    """A cell over the maneuvers: the figure with its interval, and the share lost; where it is
    undefined, on which maneuvers every episode lost control."""
    if r[key] == LOST:
        on = f" on {r['lost_on'].replace(' ', ', ')}" if r["lost_on"] else ""
        return LOST + on + _lost(r["lost_control_rate"])
    return _interval(r[key], r[low], r[high], scale, digits) + _lost(r["lost_control_rate"])


def _grid(
    title: str,
    rows: Sequence[Mapping[str, Any]],
    column: str,
    cell: Callable[[Mapping[str, Any]], str],
) -> list[str]:
    """A table: a row per point (in the order of ``rows``), a column per value of ``column``."""
    columns = list(dict.fromkeys(r[column] for r in rows))
    at = {(r["label"], r[column]): r for r in rows}
    lines = [title, "", "| point | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    for label in dict.fromkeys(r["label"] for r in rows):
        cells = [cell(at[label, c]) if (label, c) in at else "—" for c in columns]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _sets(e: Error) -> str:
    if e.target == PARAMS:
        return f"the vehicle's {e.field} (the controllers' model kept)"
    return ", ".join([e.field, *(f for f, _ in e.also)])


def markdown(result: RobustnessStudy) -> str:
    """``robustness.md``: what was flown; over the maneuvers, each controller's RMS error and
    energy at every point; the saving of MIM over SCFM; then maneuver by maneuver, each
    controller's RMS error, energy and lost-control rate."""
    agents = list(dict.fromkeys(r["agent"] for r in result.rows))
    learned = {r["agent"]: r["training_seeds"] for r in result.rows if r["training_seeds"]}
    seeds = result.seeds
    lines = [
        "# Robustness: the controllers under model error",
        "",
        f"Maneuvers {', '.join(result.tasks)}; {len(seeds)} episode seeds per run ({seeds[0]} to {seeds[-1]})"
        + (
            f", and {len(result.joint_seeds)} under the joint draws ({joint_text(result.joint)})"
            if result.joint_seeds
            else ""
        )
        + ". Controllers: "
        + ", ".join(f"{a} ({learned[a]} training seeds)" if a in learned else a for a in agents)
        + ".",
        "",
        "Points: the nominal vehicle, once, shared by every error; then one error at a time:",
        "",
        *(f"- {e.name.replace('_', ' ')}: {_sets(e)}: {', '.join(e.text(v) for v in e.values)}" for e in result.errors),
        *(
            [f"- joint draws: {joint_text(result.joint)}, each episode seed its own vehicle"]
            if result.joint_seeds
            else []
        ),
        "",
    ]
    if result.summary:
        lines += _grid(
            f"## Over the maneuvers: RMS tracking error (cm), geometric mean over {len(result.tasks)} [95 % CI]",
            result.summary,
            "agent",
            lambda r: _summary_cell(r, "rms_gmean_m", "rms_ci_low_m", "rms_ci_high_m", 100.0, 2),
        )
        lines += _grid(
            f"## Over the maneuvers: energy (J), geometric mean over {len(result.tasks)} [95 % CI]",
            result.summary,
            "agent",
            lambda r: _summary_cell(r, "energy_gmean_J", "energy_ci_low_J", "energy_ci_high_J", 1.0, 3),
        )
    for mim, scfm in dict.fromkeys((r["mim"], r["scfm"]) for r in result.savings):
        mine = [r for r in result.savings if (r["mim"], r["scfm"]) == (mim, scfm)]
        lines += _grid(
            f"## The energy saving of {mim} over {scfm}, 1 - E_{mim} / E_{scfm} (%) [95 % CI]",
            mine,
            "maneuver",
            lambda r: _interval(r["saving"], r["saving_ci_low"], r["saving_ci_high"], 100.0, 1),
        )
    for maneuver in result.tasks:
        mine = [r for r in result.rows if r["maneuver"] == maneuver]
        lines += _grid(
            f"## {maneuver}: RMS tracking error (cm) [95 % CI] · energy (J)",
            mine,
            "agent",
            _maneuver_cell,
        )
    same = [
        label
        for label in dict.fromkeys(r["label"] for r in result.rows)
        if all(r["as_nominal"] for r in result.rows if r["label"] == label)
    ]
    if same:
        lines += [
            f"Flown as the nominal point by every controller, every episode's energy and error to within "
            f"{AS_NOMINAL_RTOL:g}: {', '.join(same)}.",
            "",
        ]
    lines += [
        "Intervals: 95 % percentile bootstrap of the mean, over the training seeds of a learned policy (each the mean "
        "of its episodes) and over the episode seeds of a hand-tuned controller. The RMS error and the energy are over "
        "the episodes that kept control (a lost episode ends early); (n % lost): the share of episodes that lost "
        f"control; {LOST}: every episode (every policy) lost control, and the figure is undefined. The saving is over "
        "the episode seeds that both controllers kept control on (the same initial state and vehicle for both). Under "
        "every error the controllers and the action scaling keep the nominal model (its trim): the vehicle does not "
        f"know its error. One step is {STEP_MS:.0f} ms.",
    ]
    return "\n".join(lines) + "\n"
