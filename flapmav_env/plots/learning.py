"""The picture of training: learning curves of saved policies, one panel per group of
policies trained alike but for their seed (training/plot_learning.py computes the curves
from the policies' ``progress.csv``)."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from . import pyplot


@dataclass
class Curve:
    """A group's learning curve: the mean episode return over its seeds at each step, and
    the band drawn around it (for one seed, the band is the curve)."""

    title: str
    steps: Sequence[float]
    mean: Sequence[float]
    low: Sequence[float]
    high: Sequence[float]
    seeds: int


def plot_learning_curves(
    curves: Sequence[Curve], path: Path, band: str = "95 % bootstrap CI of the mean", columns: int = 5
) -> Path:
    """One panel per curve, ``columns`` to a row: the mean with its band (named by ``band``)."""
    if columns < 1:
        raise ValueError(f"columns = {columns} must be at least 1")
    if not curves:
        raise ValueError("curves is empty: there is nothing to plot")
    plt = pyplot()
    cols = min(columns, len(curves))
    rows = math.ceil(len(curves) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.5 * cols, 3.8 * rows), constrained_layout=True, squeeze=False)
    for ax, c in zip(axes.flat, curves):
        ax.fill_between(c.steps, c.low, c.high, alpha=0.3, lw=0, label=band if c.seeds > 1 else None)
        ax.plot(c.steps, c.mean, label=f"mean of {c.seeds} seed{'s' if c.seeds > 1 else ''}")
        ax.set(xlabel="environment steps", ylabel="mean episode return")
        ax.set_title(textwrap.fill(c.title, 48), fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    for ax in axes.flat[len(curves) :]:
        ax.axis("off")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
