"""The robustness study's picture (``flapmav robustness``): degradation curves, a column of
panels per error parameter (and one for the joint draws), a line per controller."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..study.robustness import ERRORS, JOINT_NAME, LOST, NOMINAL, Error
from . import pyplot

_STYLE = {"MIM": ("tab:blue", "s"), "MIM+roll": ("tab:cyan", "^"), "SCFM": ("tab:orange", "D")}
_PALETTE = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:gray")

#: The rows of panels: (key of the figure, of its interval's ends, the axis label, the scale).
_ROWS: tuple[tuple[str, str | None, str | None, str, float], ...] = (
    ("rms_gmean_m", "rms_ci_low_m", "rms_ci_high_m", "RMS tracking error (cm)", 100.0),
    ("energy_gmean_J", "energy_ci_low_J", "energy_ci_high_J", "energy (J)", 1.0),
    ("lost_control_rate", None, None, "lost control (% of episodes)", 100.0),
)


def _scale(ax: Any, key: str, ys: Sequence[float]) -> None:
    """The lost-control rate from 0 %; a figure on a log scale where the panel's values span
    more than a decade."""
    if key == "lost_control_rate":
        ax.set_ylim(-2.0, max(10.0, 1.1 * max(ys, default=0.0)))
        return
    positive = [y for y in ys if y > 0]
    if positive and max(positive) > 10 * min(positive):
        ax.set_yscale("log")


def plot_robustness(
    summary: Sequence[Mapping[str, Any]], path: Path, errors: Sequence[Error] = ERRORS, title: str = ""
) -> Path:
    """Rows of :func:`flapmav_env.study.robustness.summary` (over the maneuvers) or rows of
    one maneuver in its form: per error parameter of ``errors`` in the rows, a column of
    panels (RMS error, energy, lost-control rate) against the error's value, the nominal
    point marked by a dotted line; the joint draws, where there are some, beside the nominal
    point in a last column. A learned group's interval is a band, a baseline's a bar; a
    figure that is undefined (every episode lost control) is left out of its line."""
    plt = pyplot()
    present = {r["error"] for r in summary}
    shown = [e for e in errors if e.name in present]
    joint = JOINT_NAME in present
    agents = list(dict.fromkeys(r["agent"] for r in summary))
    learned = {r["agent"] for r in summary if r["training_seeds"]}
    others = [a for a in agents if a not in _STYLE]
    colours = {a: _STYLE[a][0] for a in agents if a in _STYLE} | {
        a: _PALETTE[i % len(_PALETTE)] for i, a in enumerate(others)
    }
    markers = {a: _STYLE[a][1] if a in _STYLE else "o" for a in agents}
    at = {(r["agent"], r["error"], r["value"]): r for r in summary}
    cols = len(shown) + joint
    fig, axes = plt.subplots(
        len(_ROWS), cols, figsize=(3.4 * cols, 2.8 * len(_ROWS) + 0.8), squeeze=False, constrained_layout=True
    )
    for j, e in enumerate(shown):
        xs = [e.axis(e.nominal)] + [e.axis(v) for v in e.values]
        for i, (key, low, high, label, scale) in enumerate(_ROWS):
            ax = axes[i, j]
            seen = []
            for a in agents:
                rows = [at.get((a, NOMINAL, None))] + [at.get((a, e.name, v)) for v in e.values]
                line = sorted(
                    ((x, r) for x, r in zip(xs, rows) if r is not None and r[key] != LOST and math.isfinite(r[key])),
                    key=lambda p: p[0],
                )
                if not line:
                    continue
                x = [p[0] for p in line]
                y = [p[1][key] * scale for p in line]
                seen += y
                ax.plot(x, y, "-", marker=markers[a], ms=4, color=colours[a], label=a)
                if low is None or high is None:
                    continue
                lows = [p[1][low] * scale for p in line]
                highs = [p[1][high] * scale for p in line]
                if a in learned:
                    ax.fill_between(x, lows, highs, color=colours[a], alpha=0.15, lw=0)
                else:
                    spread = [[m - lo for m, lo in zip(y, lows)], [hi - m for m, hi in zip(y, highs)]]
                    ax.errorbar(x, y, yerr=spread, fmt="none", ecolor=colours[a], elinewidth=0.8, capsize=2)
            ax.axvline(e.axis(e.nominal), color="k", ls=":", lw=0.8)
            _scale(ax, key, seen)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(e.name.replace("_", " "))
            if i == len(_ROWS) - 1:
                ax.set_xlabel(e.label, fontsize=8)
            if j == 0:
                ax.set_ylabel(label)
    if joint:
        j = cols - 1
        for i, (key, low, high, label, scale) in enumerate(_ROWS):
            ax = axes[i, j]
            points: list[float] = []
            for k, a in enumerate(agents):
                offset = (k - (len(agents) - 1) / 2) * 0.6 / max(len(agents), 1)
                for slot, name in ((0, NOMINAL), (1, JOINT_NAME)):
                    r = at.get((a, name, None))
                    if r is None or r[key] == LOST:
                        continue
                    mid = r[key] * scale
                    points.append(mid)
                    err = None if low is None or high is None else [[mid - r[low] * scale], [r[high] * scale - mid]]
                    ax.errorbar(slot + offset, mid, yerr=err, fmt=markers[a], ms=4, color=colours[a], capsize=2)
            ax.set_xticks([0, 1], ["nominal", "joint draws"])
            ax.set_xlim(-0.6, 1.6)
            _scale(ax, key, points)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title("joint draws")
            if cols == 1:
                ax.set_ylabel(label)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=8)
    fig.suptitle(title or "Under model error: the controllers over the maneuvers (geometric means; dotted: nominal)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
