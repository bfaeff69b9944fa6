"""Sampling throughput of the two trainers on one training config (``flapmav bench-scale``):
RLlib with 0, 1, 2 ... env runners against stable-baselines3, both as the training scripts
run them (training/train_rllib.py, training/train_ppo.py), for a few iterations each.

- **Sampling**: environment steps per second of the collection phase alone (RLlib's
  ``env_runner_sampling_timer``: the driver's wait for the runners' batches, inference and
  connectors included; SB3's ``collect_rollouts``, inference included).
- **Training**: environment steps per second of whole iterations (sampling plus the learner).

The first iteration of each case is a warm-up and is not counted. Ray must be initialised
for the RLlib cases (the command does it, on this machine). Needs the ``train`` and
``scale`` extras.
"""

from __future__ import annotations

import time
from typing import Any

#: The columns of scale.csv.
COLUMNS = (
    "trainer",
    "env_runners",
    "num_envs",
    "steps_per_iteration",
    "iterations",
    "sampling_steps_per_s",
    "training_steps_per_s",
)


def rllib(cfg: dict[str, Any], env_runners: int, iterations: int = 3, seed: int = 0) -> dict[str, Any]:
    """RLlib PPO (:func:`flapmav_env.envs.rllib.build_algorithm`) with ``env_runners`` remote
    runners (0: sampling in this process)."""
    import torch

    from ..envs import rllib as rl

    torch.set_num_threads(1)
    algo = rl.build_algorithm(cfg, seed, env_runners)
    try:
        lifetime = ("env_runners", "num_env_steps_sampled_lifetime")
        warm = algo.train()  # the warm-up iteration
        sampling, wall = 0.0, 0.0
        for _ in range(iterations):
            result = algo.train()
            sampling += float(result["timers"]["env_runner_sampling_timer"])
            wall += float(result["time_this_iter_s"])
        sampled = int(result[lifetime[0]][lifetime[1]]) - int(warm[lifetime[0]][lifetime[1]])
    finally:
        algo.stop()
    return _row("RLlib", env_runners, cfg, sampled, iterations, sampling, wall)


def sb3(cfg: dict[str, Any], iterations: int = 3, seed: int = 0) -> dict[str, Any]:
    """SB3 PPO as training/train_ppo.py builds it (VecMonitor, VecNormalize, torch on one thread)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from ..envs.sb3 import FlapMavVecEnv

    class Clock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rollouts: list[float] = []
            self.started: list[float] = []

        def _on_rollout_start(self) -> None:
            self.t0 = time.perf_counter()
            self.started.append(self.t0)

        def _on_rollout_end(self) -> None:
            self.rollouts.append(time.perf_counter() - self.t0)

        def _on_step(self) -> bool:
            return True

    torch.set_num_threads(1)
    venv = VecNormalize(VecMonitor(FlapMavVecEnv(cfg["env_id"], cfg["num_envs"], **cfg["env"])), **cfg["normalize"])
    venv.seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0, **cfg["ppo"])
    per = model.n_steps * cfg["num_envs"]
    clock = Clock()
    model.learn((iterations + 1) * per, callback=clock)
    end = time.perf_counter()
    venv.close()
    # Iteration k runs from rollout k's start to rollout k + 1's (the last to the end).
    wall = (clock.started[2:] + [end])[:iterations]
    starts = clock.started[1 : iterations + 1]
    return _row(
        "SB3",
        0,
        cfg,
        per * iterations,
        iterations,
        sum(clock.rollouts[1 : iterations + 1]),
        sum(w - s for w, s in zip(wall, starts)),
    )


def _row(
    trainer: str, env_runners: int, cfg: dict[str, Any], steps: int, iterations: int, sampling_s: float, wall_s: float
) -> dict[str, Any]:
    return {
        "trainer": trainer,
        "env_runners": env_runners,
        "num_envs": cfg["num_envs"],
        "steps_per_iteration": steps // iterations,
        "iterations": iterations,
        "sampling_steps_per_s": steps / sampling_s,
        "training_steps_per_s": steps / wall_s,
    }


def markdown(rows: list[dict[str, Any]], env_id: str) -> str:
    """The table of ``rows`` as Markdown."""
    lines = [
        f"| trainer ({env_id}) | env runners | vehicles | steps per iteration | sampling (steps/s) | training (steps/s) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        runners = (
            "—" if r["trainer"] == "SB3" else ("0 (in the driver)" if r["env_runners"] == 0 else str(r["env_runners"]))
        )
        lines.append(
            f"| {r['trainer']} | {runners} | {r['num_envs']} | {r['steps_per_iteration']:,} "
            f"| {r['sampling_steps_per_s']:,.0f} | {r['training_steps_per_s']:,.0f} |"
        )
    return "\n".join(lines) + "\n"
