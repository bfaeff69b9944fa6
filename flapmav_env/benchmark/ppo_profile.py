"""Where PPO's time goes (``flapmav bench-throughput --ppo-config FILE``): stable-baselines3
PPO on a training config's environment, as ``training/train_ppo.py`` runs it (torch on
one thread, the environments on the cores), timed for a few rollouts. The share of wall
time spent in the environment (the SB3 adapter's ``step_wait`` and ``reset``, VecMonitor
and VecNormalize included) is what the throughput issue bounds.

With more environments than the config's, each rollout keeps the config's number of
steps per rollout (``n_steps`` x ``num_envs``), so that the learner's work per rollout is
the same and only the batch of the environment changes.

The defaults (:func:`defaults`, ``ppo_defaults.csv`` and ``.md``): the same PPO written as
SB3's documentation writes it, with every library default (torch's own thread count, the
environment's own), against torch on one thread and the environment on one thread, all
four pairs. Each pair runs in a fresh Python process, since ``torch.set_num_threads`` holds
for the whole process and a pair that leaves torch at its default must never have called it.

Needs the ``train`` extra.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import time
from typing import Any

#: The columns of the PPO profile.
PPO_COLUMNS = ("env_id", "num_envs", "n_steps", "steps", "wall_s", "steps_per_s", "env_s", "env_share", "others_share")

#: The columns of the defaults: a row per thread setting and round. ``torch_threads`` and
#: ``env_threads`` are ``"default"`` (never set) or the count that was set;
#: ``torch_threads_used`` is what torch ran with.
DEFAULTS_COLUMNS = (
    "round",
    "torch_threads",
    "env_threads",
    "torch_threads_used",
    *PPO_COLUMNS,
)

#: The thread settings of the defaults, (torch, environment): None leaves the library's
#: default; the first is every default.
SETTINGS: tuple[tuple[int | None, int | None], ...] = ((None, None), (None, 1), (1, None), (1, 1))


def _busy_s() -> float | None:
    """The CPU seconds the whole machine has been busy since boot (None off Linux)."""
    try:
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:8]]
    except (OSError, ValueError):
        return None
    return (sum(v) - v[3] - v[4]) / os.sysconf("SC_CLK_TCK")


def profile(
    cfg: dict[str, Any],
    num_envs: int,
    rollouts: int = 3,
    seed: int = 0,
    torch_threads: int | None = 1,
    env_threads: int | None = None,
) -> dict[str, Any]:
    """PPO on ``cfg`` (see :func:`flapmav_env.learn.config.train_config`) with ``num_envs``
    environments for ``rollouts`` rollouts: steps per second and the environment's share.
    ``torch_threads`` (as ``training/train_ppo.py``: 1) is passed to
    ``torch.set_num_threads`` (which then holds for the process), None leaves torch's
    default; ``env_threads`` is the environment's ``threads`` (None: its default).
    ``others_share`` is the share of the machine's CPU time that other processes took
    during the run (NaN where that cannot be read): this VM has tenants of its own, and
    torch at its default thread count slows down most when they run."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from ..envs.sb3 import FlapMavVecEnv
    from ..learn.train import timed as clocked

    ppo = dict(cfg["ppo"])
    per_rollout = int(ppo.get("n_steps", 2048)) * int(cfg["num_envs"])
    n_steps = max(1, per_rollout // num_envs)
    ppo["n_steps"] = n_steps
    ppo["batch_size"] = min(int(ppo.get("batch_size", 64)), n_steps * num_envs)
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    env_kwargs = dict(cfg["env"])
    if env_threads is not None:
        env_kwargs["threads"] = env_threads
    timed = clocked(VecMonitor(FlapMavVecEnv(cfg["env_id"], num_envs, **env_kwargs)))
    venv = VecNormalize(timed, **cfg["normalize"])
    venv.seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0, **ppo)
    steps = rollouts * n_steps * num_envs
    busy0, own0, t0 = _busy_s(), time.process_time(), time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    busy1, own1 = _busy_s(), time.process_time()
    cores = os.cpu_count() or 1
    others = math.nan if busy0 is None or busy1 is None else max(0.0, busy1 - busy0 - (own1 - own0)) / (cores * wall)
    venv.close()
    return {
        "env_id": cfg["env_id"],
        "num_envs": num_envs,
        "n_steps": n_steps,
        "steps": steps,
        "wall_s": wall,
        "steps_per_s": steps / wall,
        "env_s": timed.seconds,
        "env_share": timed.seconds / wall,
        "others_share": others,
    }


def markdown(rows: list[dict[str, Any]], target_share: float) -> str:
    """The profile as Markdown, with the target on the environment's share."""
    lines = [
        "| environment | envs | steps per rollout | steps | wall time (s) | steps/s | environment's share of wall time |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['env_id']} | {r['num_envs']} | {r['n_steps'] * r['num_envs']:,} | {r['steps']:,} | {r['wall_s']:.1f} "
            f"| {r['steps_per_s']:,.0f} | {r['env_share']:.0%} |"
        )
    first = rows[0]
    met = "yes" if first["env_share"] <= target_share else "**no**"
    lines += [
        "",
        "| target | measured | met |",
        "|---|---|---|",
        f"| the environment ≤ {target_share:.0%} of PPO's wall time with the committed config ({first['num_envs']} envs) "
        f"| {first['env_share']:.0%} | {met} |",
    ]
    return "\n".join(lines) + "\n"


#: Run in a fresh interpreter by :func:`defaults`: one setting's profile, read from stdin
#: as JSON, written to stdout as JSON.
_CHILD = """
import json, sys
import torch
from flapmav_env.benchmark.ppo_profile import profile
a = json.load(sys.stdin)
row = profile(a["cfg"], a["num_envs"], a["rollouts"], torch_threads=a["torch_threads"], env_threads=a["env_threads"])
row["torch_threads_used"] = torch.get_num_threads()
sys.stdout.write(json.dumps(row))
"""


def _setting_label(threads: int | None) -> str:
    return "default" if threads is None else str(threads)


def defaults(
    cfg: dict[str, Any],
    rounds: int = 3,
    rollouts: int = 3,
    settings: tuple[tuple[int | None, int | None], ...] = SETTINGS,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """PPO on ``cfg`` with its own number of environments, for each (torch threads,
    environment threads) of ``settings`` (None: the library's default) in a fresh Python
    process each, the settings taking turns over ``rounds`` rounds (the host's other
    tenants slow the VM down in bursts; interleaving spreads a burst over the settings).
    A row per setting and round (:data:`DEFAULTS_COLUMNS`)."""
    rows = []
    for r in range(rounds):
        for torch_threads, env_threads in settings:
            arg = {
                "cfg": cfg,
                "num_envs": int(cfg["num_envs"]),
                "rollouts": rollouts,
                "torch_threads": torch_threads,
                "env_threads": env_threads,
            }
            out = subprocess.run(
                [sys.executable, "-c", _CHILD], input=json.dumps(arg), capture_output=True, text=True, check=False
            )
            if out.returncode != 0:
                raise RuntimeError(f"the PPO profile's process failed ({out.returncode}):\n{out.stderr[-2000:]}")
            row = json.loads(out.stdout)
            row.update(round=r, torch_threads=_setting_label(torch_threads), env_threads=_setting_label(env_threads))
            rows.append({k: row[k] for k in DEFAULTS_COLUMNS})
            if progress:
                print(
                    f"  ppo defaults round {r + 1}/{rounds}: torch {row['torch_threads']}, env {row['env_threads']}: "
                    f"{row['steps_per_s']:,.0f} steps/s, env {row['env_share']:.0%}",
                    file=sys.stderr,
                )
    return rows


def markdown_defaults(rows: list[dict[str, Any]], target: float) -> str:
    """The defaults as Markdown: each setting's best round (and the median of its rounds),
    against the best setting, with the target on every default."""
    settings: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        settings.setdefault((r["torch_threads"], r["env_threads"]), []).append(r)
    best = {k: max(v, key=lambda r: r["steps_per_s"]) for k, v in settings.items()}
    top = max(b["steps_per_s"] for b in best.values())
    first = rows[0]
    rounds = max(len(v) for v in settings.values())
    lines = [
        f"SB3 PPO on {first['env_id']} ({first['num_envs']} envs, {first['n_steps'] * first['num_envs']:,} steps "
        f"per rollout, {first['steps']:,} steps), each thread setting in a fresh process, the settings taking turns "
        f"over {rounds} round(s); steps/s and the environment's share are of each setting's best round.",
        "",
        "| torch threads | environment threads | torch ran on | steps/s (best) | steps/s (median) "
        "| of the best setting | environment's share of wall time | other processes' share of the CPU |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for (t, e), b in best.items():
        median = statistics.median(r["steps_per_s"] for r in settings[(t, e)])
        lines.append(
            f"| {t} | {e} | {b['torch_threads_used']} | {b['steps_per_s']:,.0f} | {median:,.0f} "
            f"| {b['steps_per_s'] / top:.0%} | {b['env_share']:.0%} | {b['others_share']:.0%} |"
        )
    default = best.get(("default", "default"))
    if default is None:
        measured, met = "not measured", "**no**"
    else:
        ratio = default["steps_per_s"] / top
        measured, met = f"{ratio:.1%}", "yes" if ratio >= target else "**no**"
    lines += [
        "",
        "| target | measured | met |",
        "|---|---|---|",
        f"| every default (torch's threads, the environment's threads) ≥ {target:.0%} of the best setting's steps/s "
        f"| {measured} | {met} |",
    ]
    return "\n".join(lines) + "\n"
