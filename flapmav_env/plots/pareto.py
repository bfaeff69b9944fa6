"""The energy-tracking Pareto front (``flapmav evaluate``): per maneuver, energy against RMS
tracking error of every agent, with the 95 % intervals of :mod:`flapmav_env.study.aggregate`.
Learned policies of one kind are joined in the order of their energy weight (the specialists
of every maneuver are one kind, a budget in their names a note on the point); the baselines
are single points."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..study.aggregate import kind
from . import pyplot

_NAME = re.compile(r"PPO-(?P<actuation>[A-Za-z+-]+?) w(?P<w>[0-9.e+-]+)(?P<rest>.*)")
_STYLE = {"MIM": ("tab:blue", "s"), "MIM+roll": ("tab:cyan", "^"), "SCFM": ("tab:orange", "D")}
# The other learned kinds (residuals, the generalist of every regime, specialists), a colour
# each, the same on every panel.
_PALETTE = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:gray", "gold", "navy")


def plot_pareto(agg: Sequence[dict[str, Any]], path: Path) -> Path:
    """One panel per maneuver of ``agg`` (rows of :func:`flapmav_env.study.aggregate.aggregate`).
    A hollow marker: the agent lost control in some episode (its energy is of shorter
    flights)."""
    plt = pyplot()
    maneuvers = list(dict.fromkeys(r["maneuver"] for r in agg))
    parsed = {name: _parse(name, maneuvers) for name in dict.fromkeys(r["agent"] for r in agg if r["training_seeds"])}
    kinds = [p[0] for p in parsed.values() if p]
    colors = {k: _STYLE[k[0]][0] for k in kinds if k[0] in _STYLE and not k[1]}
    others = [k for k in dict.fromkeys(kinds) if k not in colors]
    colors |= {k: _PALETTE[i % len(_PALETTE)] for i, k in enumerate(others)}
    cols = 4
    nrows = math.ceil(len(maneuvers) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.6 * nrows), constrained_layout=True, squeeze=False)
    for ax, maneuver in zip(axes.flat, maneuvers):
        rows = [r for r in agg if r["maneuver"] == maneuver]
        lines: dict[tuple[str, str], list[tuple[float, str, dict[str, Any]]]] = {}
        for r in rows:
            if r["training_seeds"] and (p := parsed.get(r["agent"])):
                kind, w, note = p
                lines.setdefault(kind, []).append((w, note, r))
        for (actuation, rest), points in lines.items():
            points.sort(key=lambda p: (p[0], p[1]))
            color = colors[actuation, rest]
            xs = [r["rms_error_m"] * 100 for _, _, r in points]
            ys = [r["energy_J"] for _, _, r in points]
            ax.plot(xs, ys, "-", color=color, alpha=0.5, lw=1)
            for w, note, r in points:
                _point(ax, r, color, "o", None)
                ax.annotate(
                    f"w{w:g}{note}",
                    (r["rms_error_m"] * 100, r["energy_J"]),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
            ax.plot([], [], "o-", color=color, label=f"PPO-{actuation}{rest} (w_energy)")
        for r in rows:
            if not r["training_seeds"]:
                color, marker = _STYLE.get(r["agent"], ("black", "x"))
                _point(ax, r, "black", marker, f"{r['agent']} (hand-tuned)", face=color)
        ax.set_xscale("log")
        ax.set(title=maneuver, xlabel="RMS tracking error (cm)", ylabel="energy (J)")
        ax.grid(alpha=0.3, which="both")
    for ax in axes.flat[len(maneuvers) :]:
        ax.axis("off")
    legend: dict[str, Any] = {}
    for ax in axes.flat[: len(maneuvers)]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, handle)
    spare = axes.flat[len(maneuvers)] if len(maneuvers) < axes.size else axes.flat[0]
    spare.legend(list(legend.values()), list(legend), loc="center", fontsize=9)
    fig.suptitle("Energy against tracking error, 95 % intervals (learned: over training seeds)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _parse(name: str, maneuvers: Sequence[str]) -> tuple[tuple[str, str], float, str] | None:
    """A learned agent's kind (its actuation and the rest of its name, one colour and one
    line per panel), its energy weight and a note for its point. The specialists of every
    maneuver are one kind, ``(specialist)``; a budget in the name goes into the note."""
    m = _NAME.fullmatch(name)
    if not m:
        return None
    rest, note = m["rest"], ""
    if kind(name, maneuvers) == "specialist":  # its maneuver is its first note
        notes = ["specialist", *rest.strip()[1:-1].split(", ")[1:]]
        if notes[-1].endswith("M steps"):  # the budget, last (policy_names)
            note = f", {notes.pop()}"
        rest = f" ({', '.join(notes)})"
    return (m["actuation"], rest), float(m["w"]), note


def _point(ax: Any, r: dict[str, Any], color: str, marker: str, label: str | None, face: str | None = None) -> None:
    x, y = r["rms_error_m"] * 100, r["energy_J"]
    xerr = [[x - r["rms_ci_low_m"] * 100], [r["rms_ci_high_m"] * 100 - x]]
    yerr = [[y - r["energy_ci_low_J"]], [r["energy_ci_high_J"] - y]]
    lost = r["lost_control_rate"] > 0
    ax.errorbar(
        [x],
        [y],
        xerr=xerr,
        yerr=yerr,
        fmt=marker,
        color=color,
        ms=6,
        capsize=2,
        label=label,
        mfc="none" if lost else (face or color),
        mec=face or color,
    )
