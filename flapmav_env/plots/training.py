"""The picture of the training benchmark (``flapmav bench-training``): ``training.png``,
the evaluations' RMS error against wall time, one colour per learner (a line per seed),
with MIM's level marked; one panel per task."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import pyplot


def plot_training(curves: Sequence[dict[str, Any]], rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """``curves`` and ``rows`` as :mod:`flapmav_env.benchmark.training` writes them."""
    plt = pyplot()
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    fig, axes = plt.subplots(1, len(tasks), figsize=(6.5 * len(tasks), 4.5), constrained_layout=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    learners = list(dict.fromkeys(r["learner"] for r in rows))
    for ax, task in zip(axes[0], tasks):
        for i, name in enumerate(learners):
            colour = colours[i % len(colours)]
            seeds = dict.fromkeys(r["seed"] for r in rows if r["learner"] == name and r["task"] == task)
            for j, seed in enumerate(seeds):
                pts = [
                    (c["wall_s"], c["rms_error_m"] * 100)
                    for c in curves
                    if (c["learner"], c["task"], c["seed"]) == (name, task, seed)
                ]
                if pts:
                    ax.plot(*zip(*pts), "-", color=colour, lw=1.2, alpha=0.8, label=name if j == 0 else None)
                    hit = next(
                        (
                            r
                            for r in rows
                            if (r["learner"], r["task"], r["seed"]) == (name, task, seed) and r["reached"]
                        ),
                        None,
                    )
                    if hit is not None:
                        ax.plot(hit["time_to_mim_s"], pts[-1][1], "o", color=colour, ms=4)
        mim = next((r["mim_rms_error_m"] for r in rows if r["task"] == task and r["mim_rms_error_m"] is not None), None)
        if mim is not None:
            ax.axhline(mim * 100, color="k", ls="--", lw=1, label=f"MIM ({mim * 100:.2f} cm)")
        ax.set(
            yscale="log", xlabel="wall time from the process's start (s)", ylabel="RMS tracking error (cm)", title=task
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Evaluations during training (five episodes each); a dot where a run reached MIM's level")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
