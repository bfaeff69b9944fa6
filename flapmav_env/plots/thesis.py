"""The picture of ``flapmav thesis``: one wing over one stroke cycle at k* for several
equilibrium angles (the pitch, the angle of attack, lift and thrust, as the thesis's Fig. 5.2
and 5.3 draw them), from :func:`flapmav_env.study.wing_cycle.wing_cycle`."""

from __future__ import annotations

import math
from pathlib import Path

from ..study.wing_cycle import WingCycle
from . import pyplot


def plot_wing_cycles(cycles: dict[str, WingCycle], weight_N: float, path: Path, title: str = "") -> Path:
    """Four panels over the cycle's time t/T: psi and alpha (deg), lift and thrust of one
    wing (bw, the forces divided by ``weight_N``), one line per entry of ``cycles``."""
    if not cycles:
        raise ValueError("cycles is empty: give at least one wing cycle to draw")
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    panels = (
        ("psi", "pitch ψ (°)", 180 / math.pi),
        ("alpha", "angle of attack α (°)", 180 / math.pi),
        ("lift_N", "lift of one wing (bw)", 1 / weight_N),
        ("thrust_N", "forward thrust of one wing (bw)", 1 / weight_N),
    )
    for ax, (key, label, scale) in zip(axes.flat, panels):
        for name, c in cycles.items():
            t = (c.t_s - c.t_s[0]) / (c.t_s[-1] - c.t_s[0])
            y = getattr(c, key) * scale
            mean = f", mean {c.mean(key) * scale:+.3f}" if key.endswith("_N") else ""
            ax.plot(t, y, label=f"{name}{mean}")
        ax.axvline(0.5, color="0.6", lw=0.8, ls=":")
        ax.set(ylabel=label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set(xlabel="t / T (backstroke, then forestroke)")
    if title:
        fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
