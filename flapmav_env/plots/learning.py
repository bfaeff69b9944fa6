"""The picture of training: learning curves of saved policies, one panel each
(training/plot_learning.py draws them from the policies' ``progress.csv``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from . import pyplot


def plot_learning_curves(curves: Sequence[tuple[str, Sequence[float], Sequence[float]]], path: Path) -> Path:
    """One panel per curve ``(title, environment steps, mean episode return)``, side by side."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(curves), figsize=(6 * len(curves), 4), constrained_layout=True, squeeze=False)
    for ax, (title, steps, reward) in zip(axes[0], curves):
        ax.plot(steps, reward)
        ax.set(xlabel="environment steps", ylabel="mean episode return", title=title)
        ax.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
