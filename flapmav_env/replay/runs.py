"""What a replay shows of one run: a :class:`Run`, one row per stroke cycle (a flight's
history) or per environment step (a policy's episode), in world axes, SI, angles in rad.

- :meth:`Run.of_flight` takes a baseline's flight (:func:`flapmav_env.study.flight.fly`): its
  history's rows are the cycle starts, each with the command of that cycle.
- :func:`episode` flies one episode of an :class:`flapmav_env.study.evaluation.Agent` (a saved
  policy, or a baseline acting through the environment) on a task, one sub-environment with
  the evaluation's settings (:data:`flapmav_env.study.evaluation.EVAL_ENV`), and records the
  vehicle's state (:meth:`flapmav_env.envs.FlapMavVectorEnv.state`) at every step's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _core
from ..envs import FlapMavVectorEnv
from ..envs.policies import ACTUATION
from ..study.evaluation import EVAL_ENV, Agent
from ..study.flight import Flight


@dataclass
class Run:
    """One run as the page gets it: a name, how it actuates (``"impedance"``: k_rot and psi0
    per wing, MIM's; ``"scfm"``: omega and the split delta per wing) and per row (n rows):

    - ``t_s`` (n): the row's time (s);
    - ``position_m``, ``reference_m``, ``velocity_mps`` (n x 3): world axes;
    - ``attitude`` (n x 4): the body-to-world unit quaternion, x, y, z, w;
    - ``krot`` (n x 2, N*m/rad), ``psi0`` (n x 2, rad), ``split`` (n x 2): right and left wing;
    - ``bias`` (n, rad), ``omega`` (n, rad/s): the stroke over the row's cycle;
    - ``energy_J`` (n): energy spent before the row (MODEL.md §4);
    - ``end_s``: when the run ends.
    """

    label: str
    actuation: str
    t_s: np.ndarray
    position_m: np.ndarray
    reference_m: np.ndarray
    velocity_mps: np.ndarray
    attitude: np.ndarray
    krot: np.ndarray
    psi0: np.ndarray
    bias: np.ndarray
    omega: np.ndarray
    split: np.ndarray
    energy_J: np.ndarray
    end_s: float
    params: _core.Params = field(default_factory=_core.Params, repr=False)

    def __post_init__(self) -> None:
        if self.actuation not in ("impedance", "scfm"):
            raise ValueError(f"actuation = {self.actuation!r} is not one of 'impedance', 'scfm'")
        n = len(self.t_s)
        if n == 0:
            raise ValueError(f"run {self.label!r} has no rows")
        for name in ("position_m", "reference_m", "velocity_mps", "attitude", "krot", "psi0", "split"):
            width = 4 if name == "attitude" else 3 if name.endswith(("_m", "_mps")) else 2
            if np.shape(getattr(self, name)) != (n, width):
                raise ValueError(f"{name} has shape {np.shape(getattr(self, name))}, not ({n}, {width})")
        for name in ("bias", "omega", "energy_J"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValueError(f"{name} has shape {np.shape(getattr(self, name))}, not ({n},)")

    @property
    def error_m(self) -> np.ndarray:
        """The tracking error |p - p_ref| at each row (m)."""
        return np.linalg.norm(self.position_m - self.reference_m, axis=1)

    @property
    def speed_mps(self) -> np.ndarray:
        """The speed at each row (m/s)."""
        return np.linalg.norm(self.velocity_mps, axis=1)

    @staticmethod
    def of_flight(flight: Flight, label: str | None = None, params: _core.Params | None = None) -> Run:
        """A baseline's flight (its history's rows: the cycle starts, with the filtered
        impedance and bias and the commanded stroke of each cycle)."""
        h = flight.history
        p = params if params is not None else _core.Params()
        t = np.asarray(h["t_s"], dtype=float)
        duration = float(flight.summary["duration_s"])
        return Run(
            label=label or flight.controller.upper(),
            actuation=ACTUATION.get(flight.controller.split("+")[0], "impedance"),
            t_s=t,
            position_m=np.stack([h["x_m"], h["y_m"], h["z_m"]], axis=1),
            reference_m=np.stack([h["x_ref_m"], h["y_ref_m"], h["z_ref_m"]], axis=1),
            velocity_mps=np.stack([h["vx_mps"], h["vy_mps"], h["vz_mps"]], axis=1),
            attitude=quaternion_xyz(h["roll"], h["pitch"], h["yaw"]),
            krot=np.stack([h["krot_r"], h["krot_l"]], axis=1),
            psi0=np.stack([h["psi0_r"], h["psi0_l"]], axis=1),
            bias=np.asarray(h["bias"], dtype=float),
            omega=np.asarray(h["cmd_omega"], dtype=float),
            split=np.stack([h["cmd_split_r"], h["cmd_split_l"]], axis=1),
            energy_J=np.asarray(h["energy_J"], dtype=float),
            end_s=max(duration, float(t[-1])),
            params=p,
        )


def quaternion_xyz(roll: Any, pitch: Any, yaw: Any) -> np.ndarray:
    """The unit quaternions (n x 4: x, y, z, w) of Rx(roll) Ry(pitch) Rz(yaw), the intrinsic
    X-Y'-Z'' angles of the flight logs (MODEL.md §3.1)."""
    r, p, y = (np.asarray(a, dtype=float) / 2 for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    # q = qx(roll) * qy(pitch) * qz(yaw)
    w = cr * cp * cy - sr * sp * sy
    x = sr * cp * cy + cr * sp * sy
    yy = cr * sp * cy - sr * cp * sy
    z = cr * cp * sy + sr * sp * cy
    return np.stack([x, yy, z, w], axis=-1)


def _action_values(fields: list[dict[str, Any]], action: np.ndarray) -> dict[str, float]:
    """An action in [-1, 1] mapped onto its fields' ranges: 0 on hover, linear on each side."""
    out = {}
    for f, a in zip(fields, np.asarray(action, dtype=float)):
        side = f["high"] - f["hover"] if a >= 0 else f["hover"] - f["low"]
        out[f["name"]] = f["hover"] + a * side
    return out


def episode(agent: Agent, task: str, seed: int, label: str | None = None) -> Run:
    """One episode of ``task`` flown by ``agent`` from ``seed`` (as :func:`flapmav_env.study.evaluation.score`
    flies its first seed), one row per step: the state at the step's start and the stroke
    the step flies. A residual policy's stroke is drawn as its baseline's nominal one."""
    env = FlapMavVectorEnv(task, 1, autoreset_mode="Disabled", **{**EVAL_ENV, **agent.env_kwargs})
    try:
        act = agent.make_act(env)
        actuation = agent.env_kwargs.get("actuation", "impedance")
        residual = agent.env_kwargs.get("residual") is not None
        params = (
            _core.Params() if agent.env_kwargs.get("params") is None else _core.Params(**agent.env_kwargs["params"])
        )
        fields = env.action_fields()
        obs, _ = env.reset(seed=[seed])
        rows: list[dict[str, Any]] = []
        end = 0.0
        while True:
            state = env.state(0)
            action = act(obs)
            values = {} if residual else _action_values(fields, action[0])
            rows.append({"state": state, "reference": np.asarray(state["position"]) - obs[0, :3], **values})
            obs, _, terminated, truncated, info = env.step(action)
            end = float(info["time_s"][0]) if "time_s" in info else float(env.state(0)["time"])
            if terminated[0] or truncated[0]:
                break
    finally:
        env.close()
    omega0, split0 = params.stroke_omega, params.stroke_split
    s = [r["state"] for r in rows]
    return Run(
        label=label or agent.name,
        actuation=actuation,
        t_s=np.array([x["time"] for x in s]),
        position_m=np.array([x["position"] for x in s]),
        reference_m=np.array([r["reference"] for r in rows]),
        velocity_mps=np.array([x["mean_velocity"] for x in s]),
        attitude=np.array([x["attitude"] for x in s]),
        krot=np.array([[10.0 ** w["log10_krot"] for w in x["wings"]] for x in s]),
        psi0=np.array([[w["psi0"] for w in x["wings"]] for x in s]),
        bias=np.array([x["bias"] for x in s]),
        omega=np.array([r.get("omega", omega0) for r in rows]),
        split=np.array([[r.get("split_r", split0), r.get("split_l", split0)] for r in rows]),
        energy_J=np.array([x["energy"]["stroke"] + x["energy"]["impedance"] for x in s]),
        end_s=max(end, float(s[-1]["time"])),
        params=params,
    )


def cycle_s(omega: float) -> float:
    """The stroke period (s) at ``omega`` (rad/s)."""
    return 2 * math.pi / omega
