"""The picture of the soak (``flapmav soak``): ``soak.png``, throughput and resident memory
over the soak's time, a colour per phase."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import pyplot


def plot_soak(timeline: list[dict[str, Any]], path: Path) -> Path:
    """Vehicle-steps per second (top) and resident memory (bottom, the server's dashed)
    against time, from the rows of ``soak_timeline.csv``."""
    plt = pyplot()
    fig, (speed, memory) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, constrained_layout=True)
    for key in dict.fromkeys((r["phase"], r["autoreset"]) for r in timeline):
        rows = [r for r in timeline if (r["phase"], r["autoreset"]) == key]
        t = [r["t_s"] for r in rows]
        label = f"{key[0]} ({key[1]})"
        (line,) = speed.plot(t, [r["vehicle_steps_per_s"] for r in rows], ".-", label=label)
        memory.plot(t, [r["rss_mb"] for r in rows], ".-", color=line.get_color())
        served = [(r["t_s"], r["server_rss_mb"]) for r in rows if r["server_rss_mb"] is not None]
        if served:
            memory.plot(*zip(*served), "--", color=line.get_color(), label=f"{label}: the server")
    speed.set(ylabel="vehicle-steps per second", title="the soak: throughput and memory over time")
    speed.set_ylim(bottom=0)
    speed.legend(fontsize=8, ncol=3)
    memory.set(xlabel="time (s)", ylabel="resident memory (MB)")
    if memory.get_legend_handles_labels()[0]:  # the server's line, when there was a server phase
        memory.legend(fontsize=8)
    for ax in (speed, memory):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
