"""The learners ``flapmav train`` runs: one row each, the only list of them.

A row names the library and class, the section of a training config that holds the
learner's keyword arguments, the extra that installs it, and whether it learns off policy
(a replay buffer) or on policy (rollouts). Adding a learner with SB3's interface
(``Class("MlpPolicy", venv, seed=..., **section)``, ``learn``, ``save``, callbacks) is one
row here; :mod:`flapmav_env.learn.train` handles every such row alike. RLlib's PPO has an
interface of its own (:mod:`flapmav_env.learn.rllib`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

__all__ = ["LEARNERS", "Learner", "learner"]


@dataclass(frozen=True)
class Learner:
    """One learner: ``module.cls``, configured by the config's ``[section]``."""

    name: str
    module: str
    cls: str
    section: str
    extra: str
    off_policy: bool
    summary: str

    def load(self) -> Any:
        """The learner's class, or an ImportError that names the extra to install."""
        try:
            return getattr(importlib.import_module(self.module), self.cls)
        except ImportError as e:
            raise ImportError(
                f"algo = {self.name!r} needs the {self.extra} extra (pip install 'flapmav[{self.extra}]'): {e}"
            ) from None


LEARNERS: dict[str, Learner] = {
    row.name: row
    for row in (
        Learner("ppo", "stable_baselines3", "PPO", "ppo", "train", False, "SB3's PPO (torch)"),
        Learner("sac", "stable_baselines3", "SAC", "sac", "train", True, "SB3's SAC (torch)"),
        Learner("td3", "stable_baselines3", "TD3", "td3", "train", True, "SB3's TD3 (torch)"),
        Learner("sbx-ppo", "sbx", "PPO", "sbx-ppo", "jax", False, "SBX's PPO (SB3's JAX port)"),
        Learner("sbx-sac", "sbx", "SAC", "sbx-sac", "jax", True, "SBX's SAC (SB3's JAX port)"),
        Learner("sbx-td3", "sbx", "TD3", "sbx-td3", "jax", True, "SBX's TD3 (SB3's JAX port)"),
        # RLlib's PPO reads the [ppo] section under SB3's names (flapmav_env.envs.rllib).
        Learner("rllib-ppo", "ray.rllib.algorithms.ppo", "PPO", "ppo", "scale", False, "RLlib's PPO (torch, Ray)"),
    )
}


def learner(name: str) -> Learner:
    """The row of ``name``, or a ValueError that lists the learners."""
    if name not in LEARNERS:
        raise ValueError(f"algo = {name!r} is not one of {', '.join(LEARNERS)}")
    return LEARNERS[name]
