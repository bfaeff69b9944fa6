"""One wing's motion and forces over one stroke cycle, sample by sample (MODEL.md §2.1-§2.4):
the curves of the thesis's Fig. 5.2 and 5.3 (pitch, angle of attack, lift and thrust over a
cycle), which the core gives only as cycle means (``_core.stroke_average``).

The core exposes no per-substep history of a wing, so :func:`wing_cycle` integrates the
single-wing equations again here, in NumPy: body fixed, hover airflow (§3.4), the command
held (no filter motion, §2.4), fixed-step RK4 with the reversals on step boundaries
(§2.5), from the settled start (psi = psi0, psi_dot = 0) over ``warmup_cycles`` cycles, then
one cycle recorded. It is a diagnostic beside the core, not a second model: its cycle means
are held to ``_core.stroke_average`` in ``tests/study/test_wing_cycle.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..envs.config import Params

#: RK4 steps per half-stroke of the recorded and warm-up cycles.
STEPS_PER_HALF = 600


@dataclass(frozen=True)
class WingCycle:
    """One periodic cycle of one wing, sampled at the RK4 step boundaries: time into the
    cycle (s), stroke angle phi (rad, §2.1), pitch psi (rad), angle of attack alpha (rad,
    §2.2), lift F_Z (N, body z), forward thrust F_X (N, body x) and the in-plane force
    -s F_D along the stroke's tangent e_t, before its projection on x (N, §2.3)."""

    t_s: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    alpha: np.ndarray
    lift_N: np.ndarray
    thrust_N: np.ndarray
    tangential_N: np.ndarray

    def mean(self, key: str) -> float:
        """The cycle mean of a force, by the trapezoidal rule over the samples."""
        y = getattr(self, key)
        return float(np.trapezoid(y, self.t_s) / (self.t_s[-1] - self.t_s[0]))


def wing_cycle(
    krot: float, psi0: float = 0.0, *, params: Params | None = None, steps_per_half: int = STEPS_PER_HALF
) -> WingCycle:
    """The cycle after ``params.warmup_cycles`` cycles at stiffness ``krot`` (N·m/rad) and
    equilibrium ``psi0`` (rad), nominal stroke (A0, omega, delta, beta_phi of ``params``)."""
    p = params or Params()
    if not (krot > 0 and math.isfinite(krot)):
        raise ValueError(f"krot = {krot} must be in (0, inf) N·m/rad")
    if not abs(psi0) < math.pi / 2:
        raise ValueError(f"psi0 = {psi0} must be in (-pi/2, pi/2) rad")
    if not (isinstance(steps_per_half, int) and 4 <= steps_per_half <= 100_000):
        raise ValueError(f"steps_per_half = {steps_per_half} must be a whole number in [4, 100000]")
    a0, omega, split, bias = p.stroke_amplitude, p.stroke_omega, p.stroke_split, p.stroke_bias
    period = 2 * math.pi / omega
    r4 = p.wing_span**4
    z_cop = p.z_cop_per_span * p.wing_span
    halves = ((-1.0, 0.0, split * period, 0.0), (1.0, split * period, period, math.pi))

    def kinematics(tau: float, duration: float, phase: float) -> tuple[float, float]:
        # §2.1: phi = beta + A0 cos(w_h tau + phase), w_h = pi / D.
        w_h = math.pi / duration
        return bias + a0 * math.cos(w_h * tau + phase), -a0 * w_h * math.sin(w_h * tau + phase)

    def forces(psi: float, dpsi: float, s: float, dphi: float) -> tuple[float, float, float]:
        alpha = math.pi / 2 + s * psi  # §2.2
        c_n = 3.4 * math.sin(alpha)  # §2.3
        c_t = 0.4 * math.cos(2 * alpha) ** 2 if 0.0 <= alpha <= math.pi / 4 else 0.0
        f_n = p.rho * p.s1 * r4 * c_n * dphi**2 + p.c_rot * p.rho * p.s2 * r4 * s * dpsi * abs(dphi)
        f_t = p.rho * p.s1 * r4 * c_t * dphi**2
        return alpha, f_n, f_t

    def rhs(tau: float, y: np.ndarray, s: float, duration: float, phase: float) -> np.ndarray:
        _, dphi = kinematics(tau, duration, phase)
        _, f_n, _ = forces(y[0], y[1], s, dphi)
        ddpsi = (-p.b_psi * y[1] - krot * (y[0] - psi0) - s * z_cop * f_n) / p.j_psi  # §2.4
        return np.array([y[1], ddpsi])

    y = np.array([psi0, 0.0])
    record: list[tuple[float, ...]] = []
    for cycle in range(p.warmup_cycles + 1):
        last = cycle == p.warmup_cycles
        for s, t0, t1, phase in halves:
            duration = t1 - t0
            h = duration / steps_per_half
            for i in range(steps_per_half + (1 if last and s > 0 else 0)):
                tau = i * h
                if last:
                    phi, dphi = kinematics(tau, duration, phase)
                    alpha, f_n, f_t = forces(y[0], y[1], s, dphi)
                    drag = f_n * math.sin(alpha) + f_t * math.cos(alpha)
                    lift = f_n * math.cos(alpha) - f_t * math.sin(alpha)
                    record.append((t0 + tau, phi, y[0], alpha, lift, -s * drag * math.cos(phi), -s * drag))
                if i == steps_per_half:
                    break
                k1 = rhs(tau, y, s, duration, phase)
                k2 = rhs(tau + h / 2, y + h / 2 * k1, s, duration, phase)
                k3 = rhs(tau + h / 2, y + h / 2 * k2, s, duration, phase)
                k4 = rhs(tau + h, y + h * k3, s, duration, phase)
                y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    a = np.array(record)
    return WingCycle(*(a[:, j] for j in range(7)))
