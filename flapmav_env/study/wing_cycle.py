"""One wing's motion and forces over one stroke cycle, sample by sample (MODEL.md §2.1-§2.4):
the curves of the thesis's Fig. 5.2 and 5.3 (pitch, angle of attack, lift and thrust over a
cycle), from the core's ``wing_cycle``, the very cycle that ``_core.stroke_average``
averages (body fixed, hover airflow, the command held, after ``warmup_cycles`` cycles),
sampled at each of its substeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _core
from ..envs.config import Params

#: Substeps per cycle of the sampled cycle: the curves' resolution (the core's default, 70,
#: gives the averages; these give smooth curves, with the same averages to 1e-5).
SUBSTEPS = 1200


@dataclass(frozen=True)
class WingCycle:
    """One periodic cycle of one wing, sampled at the substep boundaries
    (``_core.WING_CYCLE_FIELDS``): time into the cycle (s), stroke angle phi (rad, §2.1),
    pitch psi (rad), angle of attack alpha (rad, §2.2), lift F_Z (N, body z), forward
    thrust F_X (N, body x) and the in-plane force -s F_D along the stroke's tangent e_t,
    before its projection on x (N, §2.3)."""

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


def wing_cycle(krot: float, psi0: float = 0.0, *, params: Params | None = None, substeps: int = SUBSTEPS) -> WingCycle:
    """The cycle after ``params.warmup_cycles`` cycles at stiffness ``krot`` (N·m/rad) and
    equilibrium ``psi0`` (rad), nominal stroke (A0, omega, delta, beta_phi of ``params``),
    integrated with ``substeps`` substeps (the core refuses a bad ``krot`` or ``psi0`` by name)."""
    p = params or Params()
    if not (isinstance(substeps, int) and 8 <= substeps <= 100_000):
        raise ValueError(f"substeps = {substeps} must be a whole number in [8, 100000]")
    if not math.isfinite(krot):
        raise ValueError(f"krot = {krot} must be in (0, inf) N·m/rad")
    c = _core.wing_cycle(krot, psi0, params=p.replace(substeps_per_cycle=substeps))
    return WingCycle(c["time_s"], c["phi"], c["psi"], c["alpha"], c["lift_N"], c["thrust_N"], c["tangential_N"])
