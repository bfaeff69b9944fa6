"""Score learned policies and the MIM and SCFM baselines on every maneuver, over seeds.

Every agent flies the maneuver tasks through the same environment code
(:class:`flapmav_env.envs.FlapMavVectorEnv`, one sub-environment per evaluation seed,
randomised initial states): a learned policy (a folder written by training/train_ppo.py,
with its ``model.zip``, ``vecnormalize.json`` and ``train_meta.json``, read without unpickling:
:mod:`flapmav_env.study.checkpoints`) and the hand-tuned
baselines acting through :class:`flapmav_env.envs.policies.BaselinePolicy` (:func:`baseline_agents`:
MIM and SCFM as the thesis steers, and MIM with its roll loop, ``MIM+roll``). A row of
:func:`score` holds, for one maneuver and agent, the mean over the evaluation seeds of the
episode energy (MODEL.md §4), the mean power, the RMS and maximum tracking error and the
lost-control rate, and the per-seed energies and RMS errors;
:mod:`flapmav_env.study.aggregate` turns the rows of policies trained alike but for their seed
into means with confidence intervals over the training seeds.

A folder given to :func:`policy_folders` is a policy, a group of policies (a folder of
``seed<S>/`` policies, as training/tune_sweep.py writes) or a study (a folder of groups).
A policy is named by what it flies and its energy weight: ``PPO-MIM w2`` is a policy that
commands the springs (the impedance actuation, MIM's) trained at ``w_energy`` = 2 on
RandomWaypoints (the generalist); ``PPO-SCFM w2 (Hover)`` commands the SCFM stroke and
was trained on Hover; ``PPO-MIM-residual w2`` corrects MIM's own action (the environment's
``residual = "mim"``), and ``PPO-MIM+roll-residual`` MIM's with its roll loop on (the
environment's ``gains`` set ``steer.mim_roll_dk``, as ``MIM+roll`` flies). Policies scored
together that would share a name but were trained for different budgets
(``total_timesteps``) are told apart by :func:`policy_names`: every policy of that task then
carries its budget among its notes, ``PPO-MIM w8 (Hover, 2M steps)`` beside
``PPO-MIM w8 (Hover, 0.6M steps)`` and ``PPO-SCFM w8 (Hover, 0.6M steps)``, so that the
learned MIM and SCFM of one budget still pair.

A policy trained on one maneuver (a specialist: its task is one of :data:`MANEUVER_TASKS`)
is scored on that maneuver only; every other policy, and every baseline, on all of them.

``flapmav evaluate --policy DIR [--policy DIR ...] [--seeds S ...] --out DIR`` runs it;
scoring learned policies needs the ``train`` extra. With ``--video DIR`` it also records
the first evaluation seed's episode of every run of the baselines and of each group's first
policy (``<maneuver>_<agent>.mp4``, a frame per step, drawn by :mod:`flapmav_env.envs.render`),
and an animation of that policy beside MIM on the ``--side-by-side`` maneuver
(``<maneuver>_<agent>_vs_mim.gif``); videos need the ``video`` extra.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs import FlapMavVectorEnv, flown_env_id, task_of
from ..envs.config import EnvConfig
from ..envs.policies import ACTUATION, CONTROLLERS, BaselinePolicy
from .flight import with_roll_loop
from .tables import write_csv, write_versions

#: The tasks that fly a maneuver of their own (the core's task table: every row but the
#: per-episode random paths), in the table's order.
MANEUVER_TASKS: tuple[str, ...] = tuple(t["name"] for t in _core.TASK_TABLE if not t["random"])
COLUMNS = (
    "maneuver",
    "agent",
    "training_seed",
    "seeds",
    "energy_J",
    "energy_std_J",
    "duration_s",
    "mean_power_W",
    "rms_error_m",
    "max_error_m",
    "lost_control_rate",
)

Act = Callable[[np.ndarray], np.ndarray]

#: The evaluation's episode seeds by default: apart from every training run's (training
#: seed s seeds its sub-environment i with s + i, and the study's seeds are 0 to 4, with
#: 16 sub-environments each).
EVAL_SEEDS = (1000, 1001, 1002, 1003, 1004)


@dataclass
class Agent:
    """Something that acts: a name, its environment settings, an act(obs) function, and for
    a learned policy the seed it was trained with (policies of one name differ only in it)."""

    name: str
    env_kwargs: dict[str, Any]
    make_act: Callable[[FlapMavVectorEnv], Act]
    training_seed: int | None = None
    maneuver: str | None = None  # a specialist's: the one maneuver it is scored on

    def flies(self, task: str) -> bool:
        """Whether it is scored on ``task``: a specialist on its own maneuver only."""
        return self.maneuver is None or self.maneuver == task


def baseline_agent(controller: str, roll_loop: bool = False) -> Agent:
    """A hand-tuned controller, with the shipped gains: as the thesis steers, or for MIM with
    the roll loop of :data:`flapmav_env.study.flight.ROLL_LOOP` too (``MIM+roll``)."""

    def make(env: FlapMavVectorEnv) -> Act:
        policy = BaselinePolicy(controller, env)
        return lambda obs: policy.predict(obs)[0]

    kwargs: dict[str, Any] = {"actuation": ACTUATION[controller]}
    if roll_loop:
        if controller != "mim":
            raise ValueError(f"roll_loop is MIM's; controller = {controller!r}")
        kwargs["gains"] = with_roll_loop()
    return Agent(controller.upper() + ("+roll" if roll_loop else ""), kwargs, make)


def baseline_agents() -> list[Agent]:
    """The hand-tuned agents every evaluation scores: every controller of the core's table
    (MIM and SCFM as the thesis steers them), and after MIM, MIM with its roll loop (the
    best hand-tuned flier of the turn)."""
    agents = []
    for controller in CONTROLLERS:
        agents.append(baseline_agent(controller))
        if controller == "mim":
            agents.append(baseline_agent("mim", roll_loop=True))
    return agents


_DEFAULTS = {f["name"]: f["default"] for f in EnvConfig.fields()}


def _task(meta: dict[str, Any]) -> str:
    return task_of(flown_env_id(meta["env_id"], meta["config"].get("env", {})))


def policy_name(meta: dict[str, Any], budget: bool = False) -> str:
    """The name of a policy from its ``train_meta.json`` (see the module docs); with
    ``budget``, its training budget (``config.total_timesteps``) among the notes."""
    env_cfg = meta["config"].get("env", {})
    actuation = env_cfg.get("actuation", _DEFAULTS["actuation"])
    controller = next(c for c, a in ACTUATION.items() if a == actuation).upper()
    task = _task(meta)
    notes = [task] if task != "RandomWaypoints" else []
    fraction = env_cfg.get("residual_fraction")
    if env_cfg.get("residual") is not None and fraction is not None and fraction != _DEFAULTS["residual_fraction"]:
        notes.append(f"fraction {fraction:g}")  # a residual bounded otherwise than by default
    if env_cfg.get("randomize"):
        notes.append("randomised")  # trained on randomised vehicles (and noisy sensors, if set)
    if meta.get("trainer") == "rllib":
        notes.append("RLlib")
    if budget:
        notes.append(f"{meta['config']['total_timesteps'] / 1e6:g}M steps")
    own = f" ({', '.join(notes)})" if notes else ""
    gains = env_cfg.get("gains")
    steer = gains.get("steer", {}) if isinstance(gains, dict) else {}
    roll = "+roll" if steer.get("mim_roll_dk", 0) > 0 else ""  # MIM's roll loop on (as MIM+roll flies)
    kind = f"{roll}-residual" if env_cfg.get("residual") is not None else roll
    return f"PPO-{controller}{kind} w{env_cfg.get('w_energy', _DEFAULTS['w_energy']):g}{own}"


def policy_names(metas: Sequence[dict[str, Any]]) -> list[str]:
    """The names of policies scored together, from their ``train_meta.json``: each one's
    :func:`policy_name`, with the budget among the notes of every policy of a task where two
    policies of one name were trained for different budgets."""
    names = [policy_name(m) for m in metas]
    budgets: dict[str, set[int]] = {}
    for name, meta in zip(names, metas):
        budgets.setdefault(name, set()).add(meta["config"]["total_timesteps"])
    told_apart = {_task(m) for name, m in zip(names, metas) if len(budgets[name]) > 1}
    return [policy_name(m, budget=_task(m) in told_apart) for m in metas]


#: The environment settings a policy's observations and actions depend on, the vehicle and
#: the baselines' gains: a saved policy flies with these, and with the evaluation's own
#: maneuver, length and reward weights. A residual policy's action is a correction of its
#: baseline's, which flies with the gains it was trained over.
POLICY_ENV_KEYS = ("actuation", "cycles_per_step", "preview_s", "params", "gains", "residual", "residual_fraction")


def policy_env(env_cfg: dict[str, Any]) -> dict[str, Any]:
    """The settings of ``env_cfg`` (a training config's ``[env]``) that a policy flies with."""
    return {k: env_cfg[k] for k in POLICY_ENV_KEYS if k in env_cfg}


def learned_agent(folder: Path, name: str | None = None) -> Agent:
    """A PPO policy saved by training/train_ppo.py (SB3: needs the ``train`` extra) or by
    training/train_rllib.py (``"trainer": "rllib"`` in its ``train_meta.json``: needs the
    ``scale`` extra too), named ``name`` (by default, its :func:`policy_name`)."""
    import torch

    torch.set_num_threads(1)  # the same arithmetic on every machine and run
    meta = json.loads((folder / "train_meta.json").read_text())
    name = policy_name(meta) if name is None else name
    kwargs = policy_env(meta["config"].get("env", {}))
    task = _task(meta)
    maneuver = task if task in MANEUVER_TASKS else None
    if meta.get("trainer") == "rllib":
        from ..envs.rllib import RLlibPolicy

        policy = RLlibPolicy(folder / "checkpoint")

        def make(env: FlapMavVectorEnv) -> Act:
            return lambda obs: policy.predict(obs)[0]

        return Agent(name, kwargs, make, int(meta["seed"]), maneuver)

    from .checkpoints import load_ppo, read_stats

    stats = read_stats(folder / "vecnormalize.json")
    probe = FlapMavVectorEnv(task, 1, **kwargs)
    spaces = {"observation_space": probe.single_observation_space, "action_space": probe.single_action_space}
    probe.close()
    model = load_ppo(folder / "model.zip", device="cpu", **spaces)

    def make_sb3(env: FlapMavVectorEnv) -> Act:
        return lambda obs: model.predict(stats.normalize_obs(obs), deterministic=True)[0]

    return Agent(name, kwargs, make_sb3, int(meta["seed"]), maneuver)


def learned_agents(folders: Sequence[Path]) -> Iterator[Agent]:
    """The policies of ``folders`` (each a policy's), loaded one by one and named together
    (:func:`policy_names`)."""
    names = policy_names([json.loads((f / "train_meta.json").read_text()) for f in folders])
    for folder, name in zip(folders, names):
        yield learned_agent(folder, name)


def policy_folders(path: Path) -> list[Path]:
    """The policies in ``path``: itself if it is one, else those of its ``seed<S>`` folders
    (a group), else those of its groups (a study), in the order of the study's
    ``study.json`` where there is one, else by name. Seeds go in numeric order."""

    def seeds(group: Path) -> list[Path]:
        found = [d for d in group.glob("seed*") if (d / "train_meta.json").exists() and d.name[4:].isdigit()]
        return sorted(found, key=lambda d: int(d.name[4:]))

    if (path / "train_meta.json").exists():
        return [path]
    if seeds(path):
        return seeds(path)
    order = json.loads((path / "study.json").read_text())["groups"] if (path / "study.json").exists() else {}
    rank = {name: i for i, name in enumerate(order)}
    groups = sorted(
        (d for d in path.iterdir() if d.is_dir() and seeds(d)), key=lambda d: (rank.get(d.name, len(rank)), d.name)
    )
    if not groups:
        raise ValueError(f"{path} holds no policy (a train_meta.json), no seed<S>/ policies and no groups of them")
    return [p for g in groups for p in seeds(g)]


# Lost control as in ``flapmav bench``: tilt, flight box or a non-finite state, but not the
# training environments' tracking-error cut-off (a baseline lags the forward flight's
# reference by several metres without losing control).
EVAL_ENV = {"max_error_m": 1e6}


def score(agent: Agent, task: str, seeds: Sequence[int], frames: list[np.ndarray] | None = None) -> dict[str, Any]:
    """One episode per seed of ``task`` flown by ``agent``; the row of the table. If
    ``frames`` is a list, the first seed's episode is drawn into it, a frame per step."""
    render = {} if frames is None else {"render_mode": "rgb_array"}
    env = FlapMavVectorEnv(task, len(seeds), autoreset_mode="SameStep", **{**EVAL_ENV, **agent.env_kwargs, **render})
    act = agent.make_act(env)
    obs, _ = env.reset(seed=list(seeds))
    if frames is not None:
        frames.extend(env.frames([0]))
    n = len(seeds)
    done = np.zeros(n, dtype=bool)
    energy, rms, duration = np.zeros(n), np.zeros(n), np.zeros(n)
    max_err = np.zeros(n)
    lost = np.zeros(n, dtype=bool)
    while not done.all():
        obs, _, terminated, truncated, info = env.step(act(obs))
        live = ~done
        if "tracking_error_m" in info:
            step_live = live & info["_tracking_error_m"]
            max_err[step_live] = np.maximum(max_err[step_live], info["tracking_error_m"][step_live])
        ended = (terminated | truncated) & live
        if frames is not None and live[0] and not ended[0]:  # (an ended episode was reset already)
            frames.extend(env.frames([0]))
        if ended.any():
            fin = info["final_info"]
            for i in np.flatnonzero(ended):
                energy[i] = fin["episode_energy_J"][i]
                rms[i] = fin["episode_rms_error_m"][i]
                duration[i] = fin["time_s"][i]
                max_err[i] = max(max_err[i], fin["tracking_error_m"][i])
                lost[i] = bool(fin["lost_control"][i])
            done |= ended
    return {
        "maneuver": task,
        "agent": agent.name,
        "training_seed": agent.training_seed,
        "seeds": n,
        "energy_J": float(energy.mean()),
        "energy_std_J": float(energy.std()),
        "duration_s": float(duration.mean()),
        "mean_power_W": float((energy / duration).mean()),
        "rms_error_m": float(rms.mean()),
        "max_error_m": float(max_err.mean()),
        "lost_control_rate": float(lost.mean()),
        "energy_per_seed_J": energy.tolist(),
        "rms_per_seed_m": rms.tolist(),
        "lost_per_seed": lost.tolist(),
    }


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in name.lower()).strip("-").replace("--", "-")


def evaluate(
    policies: Sequence[Path],
    seeds: Sequence[int],
    out: Path | None = None,
    tasks: Sequence[str] = MANEUVER_TASKS,
    progress: bool = True,
    video: Path | None = None,
    side_by_side: str = "Square",
) -> list[dict[str, Any]]:
    """Scores every policy in ``policies`` (each a policy, a group or a study:
    :func:`policy_folders`) and the :func:`baseline_agents` on ``tasks``, over the evaluation ``seeds``;
    returns the rows of :func:`score`. If ``out`` is given, writes there ``runs.csv`` (those
    rows), ``evaluation.csv`` (:func:`flapmav_env.study.aggregate.aggregate`) and the tables of
    :mod:`flapmav_env.study.aggregate`: ``evaluation.md``, ``pareto.md``, ``actuation.md`` and ``best.md``. If
    ``video`` is given, writes the videos there (see the module docs)."""
    from tqdm import tqdm

    from ..envs import render
    from . import aggregate

    if side_by_side not in tasks:
        raise ValueError(f"side_by_side = {side_by_side!r} is not one of the evaluated tasks {', '.join(tasks)}")
    learned = list(learned_agents([p for path in policies for p in policy_folders(path)]))
    agents = learned + baseline_agents()
    filmed = {a.name: a for a in reversed(agents)}  # each name's first agent
    jobs = [(t, a) for t in tasks for a in agents if a.flies(t)]
    rows, films = [], {}
    for t, a in tqdm(jobs, desc="evaluate", unit="run", disable=not progress):
        frames: list[np.ndarray] | None = [] if video is not None and filmed[a.name] is a else None
        rows.append(score(a, t, seeds, frames))
        if frames:
            films[t, a.name] = frames
    if video is not None:
        video.mkdir(parents=True, exist_ok=True)
        fps = FlapMavVectorEnv.metadata["render_fps"]  # the default vehicle's stroke frequency
        for (t, name), frames in films.items():
            render.video(frames, str(video / f"{_slug(t)}_{_slug(name)}.mp4"), fps)
        for name in dict.fromkeys(a.name for a in learned if a.flies(side_by_side)):
            pair = {name: films[side_by_side, name], "MIM": films[side_by_side, "MIM"]}
            render.side_by_side(pair, str(video / f"{_slug(side_by_side)}_{_slug(name)}_vs_mim.gif"), fps)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "runs.csv", rows, COLUMNS)
        agg = aggregate.aggregate(rows)
        write_csv(out / "evaluation.csv", agg, aggregate.COLUMNS)
        (out / "evaluation.md").write_text(aggregate.markdown_table(agg))
        (out / "pareto.md").write_text(aggregate.pareto_table(agg))
        (out / "actuation.md").write_text(aggregate.actuation_table(agg))
        (out / "best.md").write_text(aggregate.best_table(agg))
        write_versions(out)
    return rows
