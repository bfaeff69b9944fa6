"""The pictures of the force sweep (``flapmav sweep``): heatmaps over the grid, and the two
cross-sections through hover."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..sweep import FORCES, Sections, SweepGrid
from . import pyplot


def plot_heatmaps(grid: SweepGrid, data: dict[str, np.ndarray], weight: float, k_op: float, path: Path) -> Path:
    """Lift, thrust and lateral force of one wing (in body weights: ``data`` divided by
    ``weight``) over the grid, the hover trim ``k_op`` marked."""
    plt = pyplot()
    x = grid.log10_krot()
    psi0_deg = grid.psi0_deg()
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_sections(sections: Sections, weight: float, path: Path) -> Path:
    """The two cross-sections through hover (psi0 = 0 against k_rot, k_rot = k_op against
    psi0), forces of one wing in body weights."""
    plt = pyplot()
    k_op = sections.k_op
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    for key, label in FORCES:
        ax1.plot(sections.log10_krot, sections.along_krot[key] / weight, label=label)
        ax2.plot(sections.psi0_deg, sections.along_psi0[key] / weight, label=label)
    ax1.axvline(math.log10(k_op), color="k", ls=":", label="k_op")
    ax1.axhline(0.5, color="grey", lw=0.8)
    ax1.set(xlabel="log10(k_rot / (N m/rad))", ylabel="force of one wing (bw)", title="psi0 = 0")
    ax2.axvline(0.0, color="k", ls=":")
    ax2.set(xlabel="psi0 (deg)", ylabel="force of one wing (bw)", title=f"k_rot = k_op = {k_op:.3e} N m/rad")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
