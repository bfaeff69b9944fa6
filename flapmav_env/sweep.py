"""The force sweep of one wing over log10(k_rot) x psi0 (body fixed, nominal stroke), as data.

- :func:`compute_grid`: the stroke averages on a :class:`SweepGrid`;
- :func:`cross_sections`: the two cross-sections through hover (psi0 = 0 against k_rot,
  and k_rot = k_op against psi0), each computed on its own fine line through the trim;
- :func:`write_sweep_csv`: ``sweep.csv``, one row per grid point, forces in body weights
  (bw) and power in W.

``flapmav sweep`` (:mod:`flapmav_env.cli.sweep`) writes them and draws the heatmaps and
the sections (:mod:`flapmav_env.plots.sweep`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core

# The three forces of the sweep: (key of the stroke averages, label).
FORCES = (("lift_N", "lift"), ("thrust_N", "thrust (forward +)"), ("lateral_N", "lateral (outward +)"))


@dataclass(frozen=True)
class SweepGrid:
    """The grid of a sweep: log10(k_rot / (N*m/rad)) and psi0 in degrees."""

    log10_krot_min: float = -3.5
    log10_krot_max: float = -1.0
    n_krot: int = 61
    psi0_max_deg: float = 40.0
    n_psi0: int = 41

    def __post_init__(self) -> None:
        if not self.log10_krot_min < self.log10_krot_max:
            raise ValueError(
                f"log10_krot_min = {self.log10_krot_min} must be below log10_krot_max = {self.log10_krot_max}"
            )
        for name in ("n_krot", "n_psi0"):
            n = getattr(self, name)
            if not 2 <= n <= 2001:
                raise ValueError(f"{name} = {n} is outside the allowed range [2, 2001]")
        if not 0 < self.psi0_max_deg < 90:
            raise ValueError(f"psi0_max_deg = {self.psi0_max_deg} is outside the allowed range (0, 90) deg")

    def log10_krot(self) -> np.ndarray:
        return np.linspace(self.log10_krot_min, self.log10_krot_max, self.n_krot)

    def psi0_deg(self) -> np.ndarray:
        return np.linspace(-self.psi0_max_deg, self.psi0_max_deg, self.n_psi0)


def _averages(params: _core.Params, krot: np.ndarray, psi0: np.ndarray) -> dict[str, np.ndarray]:
    return _core.stroke_average_batch(
        np.ascontiguousarray(krot, dtype=np.float64), np.ascontiguousarray(psi0, dtype=np.float64), params=params
    )


def compute_grid(params: _core.Params, grid: SweepGrid, progress: bool = True) -> dict[str, np.ndarray]:
    """Stroke averages on the grid: arrays of shape (n_psi0, n_krot), one row per psi0."""
    from tqdm import tqdm

    krot = 10.0 ** grid.log10_krot()
    rows: dict[str, list[np.ndarray]] = {}
    for psi0_deg in tqdm(grid.psi0_deg(), desc="sweep", unit="row", disable=not progress):
        out = _averages(params, krot, np.full_like(krot, math.radians(psi0_deg)))
        for key, values in out.items():
            rows.setdefault(key, []).append(values)
    return {key: np.vstack(values) for key, values in rows.items()}


@dataclass(frozen=True)
class Sections:
    """The two cross-sections through hover: stroke averages (as from
    ``stroke_average_batch``) along psi0 = 0 against log10(k_rot), and along k_rot = k_op
    against psi0."""

    k_op: float
    log10_krot: np.ndarray
    along_krot: dict[str, np.ndarray]
    psi0_deg: np.ndarray
    along_psi0: dict[str, np.ndarray]


def cross_sections(params: _core.Params, grid: SweepGrid) -> Sections:
    """The cross-sections go exactly through hover, on lines of their own: 201 points in
    log10(k_rot) and 161 in psi0, over the span of ``grid``."""
    k_op = _core.trim(params).k_op
    fine_x = np.linspace(grid.log10_krot_min, grid.log10_krot_max, 201)
    along_k = _averages(params, 10.0**fine_x, np.zeros_like(fine_x))
    fine_psi0 = np.linspace(-grid.psi0_max_deg, grid.psi0_max_deg, 161)
    along_psi0 = _averages(params, np.full_like(fine_psi0, k_op), np.radians(fine_psi0))
    return Sections(k_op, fine_x, along_k, fine_psi0, along_psi0)


def write_sweep_csv(path: Path, grid: SweepGrid, data: dict[str, np.ndarray], weight: float) -> Path:
    """``sweep.csv``: one row per grid point of ``data`` (from :func:`compute_grid`), forces
    divided by ``weight`` (N; body weights in the file)."""
    x = grid.log10_krot()
    psi0_deg = grid.psi0_deg()
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["krot", "log10_krot", "psi0_deg", "lift_bw", "thrust_bw", "lateral_bw", "stroke_power_W"])
        for i, p0 in enumerate(psi0_deg):
            for j, xj in enumerate(x):
                w.writerow(
                    [
                        f"{10.0**xj:.6e}",
                        f"{xj:.6f}",
                        f"{p0:.6f}",
                        *(f"{data[key][i, j] / weight:.8f}" for key, _ in FORCES),
                        f"{data['stroke_power_W'][i, j]:.8f}",
                    ]
                )
    return path
