"""Score learned policies and the MIM and SCFM baselines on every maneuver, over seeds.

Every agent flies every maneuver task through the same environment code
(:class:`flapmav_env.envs.FlapMavVectorEnv`, one sub-environment per seed, randomised
initial states): a learned policy (a folder written by training/train_ppo.py, with its
``model.zip``, ``vecnormalize.pkl`` and ``train_meta.json``) and the hand-tuned baselines
acting through :class:`flapmav_env.policies.BaselinePolicy`. The table holds, per maneuver
and agent, the mean over seeds of the episode energy (MODEL.md §4), the mean power, the RMS
and maximum tracking error, the lost-control rate, and the number of seeds.

``flapmav evaluate --policy DIR [--policy DIR ...] [--seeds 0 1 2 3 4] --out DIR`` runs it;
scoring learned policies needs the ``train`` extra. With ``--video DIR`` it also records the
first seed's episode of every run (``<maneuver>_<agent>.mp4``, a frame per step, drawn by
:mod:`flapmav_env.render`), and for each learned policy an animation of it beside MIM on
its own maneuver (``<maneuver>_side_by_side.gif``); videos need the ``video`` extra.
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .envs import FlapMavVectorEnv, task_of
from .policies import ACTUATION, BaselinePolicy
from .tables import write_csv

MANEUVER_TASKS = ("Hover", "Square", "Line", "Circle", "TakeoffDescent", "Forward", "Turn")
COLUMNS = (
    "maneuver",
    "agent",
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


@dataclass
class Agent:
    """Something that acts: a name, its environment settings and an act(obs) function."""

    name: str
    env_kwargs: dict[str, Any]
    make_act: Callable[[FlapMavVectorEnv], Act]


def baseline_agent(controller: str) -> Agent:
    def make(env: FlapMavVectorEnv) -> Act:
        policy = BaselinePolicy(controller, env)
        return lambda obs: policy.predict(obs)[0]

    return Agent(controller.upper(), {"actuation": ACTUATION[controller]}, make)


def learned_agent(folder: Path) -> Agent:
    """A PPO policy saved by training/train_ppo.py (needs the ``train`` extra)."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)  # the same arithmetic on every machine and run
    meta = json.loads((folder / "train_meta.json").read_text())
    with (folder / "vecnormalize.pkl").open("rb") as fh:
        norm = pickle.load(fh)
    norm.training = False
    model = PPO.load(str(folder / "model.zip"), device="cpu")
    env_cfg = meta["config"].get("env", {})
    # Only what changes the meaning of observations and actions is kept: the maneuver,
    # its length and the reward weights are the evaluation's own.
    kwargs = {k: env_cfg[k] for k in ("actuation", "cycles_per_step", "preview_s") if k in env_cfg}
    task = task_of(meta["env_id"])

    def make(env: FlapMavVectorEnv) -> Act:
        return lambda obs: model.predict(norm.normalize_obs(obs), deterministic=True)[0]

    return Agent(f"PPO ({task})", kwargs, make)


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
        "seeds": n,
        "energy_J": float(energy.mean()),
        "energy_std_J": float(energy.std()),
        "duration_s": float(duration.mean()),
        "mean_power_W": float((energy / duration).mean()),
        "rms_error_m": float(rms.mean()),
        "max_error_m": float(max_err.mean()),
        "lost_control_rate": float(lost.mean()),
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
) -> list[dict[str, Any]]:
    """Scores every learned policy and both baselines on ``tasks``; writes
    ``evaluation.csv`` and ``evaluation.md`` into ``out`` if given, and the videos into
    ``video`` if given (see the module docs)."""
    from tqdm import tqdm

    from . import render

    learned = [learned_agent(p) for p in policies]
    agents = learned + [baseline_agent("mim"), baseline_agent("scfm")]
    jobs = [(t, a) for t in tasks for a in agents]
    rows, films = [], {}
    for t, a in tqdm(jobs, desc="evaluate", unit="run", disable=not progress):
        frames: list[np.ndarray] | None = None if video is None else []
        rows.append(score(a, t, seeds, frames))
        if frames:
            films[t, a.name] = frames
    if video is not None:
        video.mkdir(parents=True, exist_ok=True)
        fps = FlapMavVectorEnv(tasks[0], 1).metadata["render_fps"]
        for (t, name), frames in films.items():
            render.video(frames, str(video / f"{_slug(t)}_{_slug(name)}.mp4"), fps)
        for agent in learned:
            own = agent.name[len("PPO (") : -1]
            if (own, agent.name) in films and (own, "MIM") in films:
                pair = {agent.name: films[own, agent.name], "MIM": films[own, "MIM"]}
                render.side_by_side(pair, str(video / f"{_slug(own)}_side_by_side.gif"), fps)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "evaluation.csv", rows, COLUMNS)
        (out / "evaluation.md").write_text(markdown_table(rows))
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| maneuver | agent | seeds | time (s) | energy (J) | mean power (W) | RMS error (m) | max error (m) | lost control |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['maneuver']} | {r['agent']} | {r['seeds']} | {r['duration_s']:.3f} "
            f"| {r['energy_J']:.3f} ± {r['energy_std_J']:.3f} | {r['mean_power_W']:.3f} | {r['rms_error_m']:.4f} "
            f"| {r['max_error_m']:.4f} | {r['lost_control_rate'] * 100:.0f} % |"
        )
    lines += [
        "",
        "An episode that keeps control lasts exactly the maneuver's duration; the time column is the mean over "
        "the seeds, shorter where control was lost.",
    ]
    return "\n".join(lines) + "\n"
