"""The force sweep of one wing over log10(k_rot) x psi0 (body fixed, nominal stroke).

``run_sweep`` writes into a folder:

- ``sweep.csv``: one row per grid point, forces in body weights (bw) and power in W;
- ``sweep_heatmaps.png``: lift, thrust and lateral force over the grid, k_op marked;
- ``sweep_sections.png``: the two cross-sections through hover (psi0 = 0 against k_rot,
  and k_rot = k_op against psi0), each computed on its own fine line through the trim.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core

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


def run_sweep(params: _core.Params, grid: SweepGrid, out_dir: Path, progress: bool = True) -> list[Path]:
    """Computes the sweep and writes the CSV and the plots into ``out_dir``; returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    weight = params.weight_N
    k_op = _core.trim(params).k_op
    data = compute_grid(params, grid, progress)
    x = grid.log10_krot()
    psi0_deg = grid.psi0_deg()

    csv_path = out_dir / "sweep.csv"
    with csv_path.open("w", newline="") as fh:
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

    heat_path = out_dir / "sweep_heatmaps.png"
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    for ax, (key, label) in zip(axes, FORCES):
        z = data[key] / weight
        lim = np.abs(z).max() if key != "lift_N" else None
        mesh = ax.pcolormesh(
            x,
            psi0_deg,
            z,
            shading="nearest",
            cmap="viridis" if lim is None else "RdBu_r",
            vmin=None if lim is None else -lim,
            vmax=lim,
        )
        if key == "lift_N":
            ax.contour(x, psi0_deg, z, levels=[0.5], colors="w", linewidths=1.2)
        ax.plot([math.log10(k_op)], [0.0], "k*", ms=10, label=f"hover: k_op = {k_op:.3e}")
        ax.set(xlabel="log10(k_rot / (N m/rad))", ylabel="psi0 (deg)", title=f"{label} of one wing (bw)")
        fig.colorbar(mesh, ax=ax)
    axes[0].legend(loc="upper right", fontsize=8)
    fig.savefig(heat_path, dpi=120)
    plt.close(fig)

    # The cross-sections go exactly through hover, on lines of their own.
    sections_path = out_dir / "sweep_sections.png"
    fine_x = np.linspace(grid.log10_krot_min, grid.log10_krot_max, 201)
    along_k = _averages(params, 10.0**fine_x, np.zeros_like(fine_x))
    fine_psi0 = np.linspace(-grid.psi0_max_deg, grid.psi0_max_deg, 161)
    along_psi0 = _averages(params, np.full_like(fine_psi0, k_op), np.radians(fine_psi0))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    for key, label in FORCES:
        ax1.plot(fine_x, along_k[key] / weight, label=label)
        ax2.plot(fine_psi0, along_psi0[key] / weight, label=label)
    ax1.axvline(math.log10(k_op), color="k", ls=":", label="k_op")
    ax1.axhline(0.5, color="grey", lw=0.8)
    ax1.set(xlabel="log10(k_rot / (N m/rad))", ylabel="force of one wing (bw)", title="psi0 = 0")
    ax2.axvline(0.0, color="k", ls=":")
    ax2.set(xlabel="psi0 (deg)", ylabel="force of one wing (bw)", title=f"k_rot = k_op = {k_op:.3e} N m/rad")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(sections_path, dpi=120)
    plt.close(fig)
    return [csv_path, heat_path, sections_path]
