"""The picture of the benchmark (``flapmav bench``): energy per maneuver, one bar per controller."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from . import pyplot


def plot_energy_bars(rows: list[dict[str, Any]], path: Path) -> Path:
    """Energy per maneuver, one bar per controller."""
    plt = pyplot()
    maneuvers = list(dict.fromkeys(r["maneuver"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    x = np.arange(len(maneuvers))
    width = 0.8 / len(controllers)
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    for i, c in enumerate(controllers):
        energy = [next(r["energy_J"] for r in rows if r["maneuver"] == m and r["controller"] == c) for m in maneuvers]
        ax.bar(x + (i - (len(controllers) - 1) / 2) * width, energy, width, label=c.upper())
    ax.set_xticks(x, maneuvers)
    ax.set_ylabel("energy (J)")
    ax.set_title("Energy per maneuver")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
