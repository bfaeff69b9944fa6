"""Where PPO's time goes (``flapmav bench-throughput --ppo-config FILE``): stable-baselines3
PPO on a training config's environment, as ``training/train_ppo.py`` runs it (torch on
one thread, the environments on the cores), timed for a few rollouts. The share of wall
time spent in the environment (the SB3 adapter's ``step_wait`` and ``reset``, VecMonitor
and VecNormalize included) is what the throughput issue bounds.

With more environments than the config's, each rollout keeps the config's number of
steps per rollout (``n_steps`` x ``num_envs``), so that the learner's work per rollout is
the same and only the batch of the environment changes.

Needs the ``train`` extra.
"""

from __future__ import annotations

import time
from typing import Any

#: The columns of the PPO profile.
PPO_COLUMNS = ("env_id", "num_envs", "n_steps", "steps", "wall_s", "steps_per_s", "env_s", "env_share")


def profile(cfg: dict[str, Any], num_envs: int, rollouts: int = 3, seed: int = 0) -> dict[str, Any]:
    """PPO on ``cfg`` (see :func:`flapmav_env.learn.config.train_config`) with ``num_envs``
    environments for ``rollouts`` rollouts: steps per second and the environment's share."""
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
    torch.set_num_threads(1)
    timed = clocked(VecMonitor(FlapMavVecEnv(cfg["env_id"], num_envs, **cfg["env"])))
    venv = VecNormalize(timed, **cfg["normalize"])
    venv.seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0, **ppo)
    steps = rollouts * n_steps * num_envs
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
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
