"""The hand-tuned baselines as policies: MIM and SCFM acting through the environment.

``BaselinePolicy("mim", env).predict(obs)`` returns the actions the Rust controller of
MODEL.md §6 takes on raw (unnormalised) observations of ``env`` (a ``FlapMavEnv``,
``FlapMavVectorEnv`` or ``flapmav_env.envs.sb3.FlapMavVecEnv``), with the SB3 ``predict``
signature, so that learned and hand-tuned controllers are scored by the same code. MIM
needs ``actuation="impedance"`` (the default), SCFM ``actuation="scfm"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _core

#: The baseline controllers, in the order of the core's controller table.
CONTROLLERS: tuple[str, ...] = tuple(c["name"] for c in _core.CONTROLLER_TABLE)
#: The actuation each baseline controller flies through (the core's controller table).
ACTUATION: dict[str, str] = {c["name"]: c["actuation"] for c in _core.CONTROLLER_TABLE}


class BaselinePolicy:
    """A baseline controller with SB3's ``predict`` interface."""

    def __init__(self, controller: str, env: Any):
        if not isinstance(controller, str) or controller not in ACTUATION:
            raise ValueError(f"controller = {controller!r} is not one of {', '.join(ACTUATION)}")
        self.controller = controller
        self.env = env

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        try:
            obs = np.asarray(observation)  # the env checks its dtype, shape and values
        except (ValueError, TypeError) as e:
            raise ValueError(f"observation is not an array of numbers ({' '.join(str(e).split())})") from None
        if obs.dtype.kind not in "fiub":
            raise TypeError(f"observation has dtype {obs.dtype}, expected real numbers (float32)")
        obs = obs.astype(np.float32, copy=False)
        if hasattr(self.env, "baseline_actions"):
            actions = self.env.baseline_actions(self.controller, obs)
        else:
            actions = self.env.unwrapped.baseline_action(self.controller, obs)
        return (actions[0] if obs.ndim == 1 and actions.ndim == 2 else actions), None
