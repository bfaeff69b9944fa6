"""The pictures of the force sweeps (``flapmav sweep``): the forces over each plane (MIM's
k_rot x psi0, SCFM's frequency x split), the cross-sections through hover, and the stroke
power over both planes."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..study.sweep import FORCES, Line, Plane
from . import pyplot


def plot_heatmaps(plane: Plane, weight: float, path: Path) -> Path:
    """Lift, thrust and lateral force of one wing (in body weights: ``plane.data`` divided
    by ``weight``) over the plane, hover marked and the hover lift (0.5 bw) drawn."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    for ax, (key, label) in zip(axes, FORCES):
        z = plane.data[key] / weight
        lim = np.abs(z).max() if key != "lift_N" else None
        mesh = ax.pcolormesh(
            plane.x,
            plane.y,
            z,
            shading="nearest",
            cmap="viridis" if lim is None else "RdBu_r",
            vmin=None if lim is None else -lim,
            vmax=lim,
        )
        if key == "lift_N":
            ax.contour(plane.x, plane.y, z, levels=[0.5], colors="w", linewidths=1.2)
        ax.plot([plane.hover[0]], [plane.hover[1]], "k*", ms=10, label=plane.hover_label)
        ax.set(xlabel=plane.x_label, ylabel=plane.y_label, title=f"{plane.name}: {label} of one wing (bw)")
        fig.colorbar(mesh, ax=ax)
    axes[0].legend(loc="upper right", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_sections(lines: Sequence[Line], weight: float, path: Path) -> Path:
    """Cross-sections through hover, side by side: the forces of one wing in body weights."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(lines), figsize=(6 * len(lines), 4.2), constrained_layout=True, squeeze=False)
    for ax, line in zip(axes[0], lines):
        for key, label in FORCES:
            ax.plot(line.x, line.data[key] / weight, label=label)
        ax.axvline(line.hover_x, color="k", ls=":", label="hover")
        ax.axhline(0.5, color="grey", lw=0.8)
        ax.set(xlabel=line.x_label, ylabel="force of one wing (bw)", title=line.title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_power(planes: Sequence[Plane], weight: float, path: Path) -> Path:
    """The stroke power of one wing (W) over each plane, with the hover-lift line (0.5 bw)
    along which the vehicle can hold its weight, and hover marked."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(planes), figsize=(6.5 * len(planes), 4.4), constrained_layout=True, squeeze=False)
    for ax, plane in zip(axes[0], planes):
        mesh = ax.pcolormesh(plane.x, plane.y, plane.data["stroke_power_W"], shading="nearest", cmap="magma")
        ax.contour(plane.x, plane.y, plane.data["lift_N"] / weight, levels=[0.5], colors="c", linewidths=1.2)
        ax.plot([plane.hover[0]], [plane.hover[1]], "w*", ms=10, label=plane.hover_label)
        ax.set(
            xlabel=plane.x_label,
            ylabel=plane.y_label,
            title=f"{plane.name}: stroke power of one wing (W); cyan: lift 0.5 bw",
        )
        ax.legend(loc="upper right", fontsize=8)
        fig.colorbar(mesh, ax=ax)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
