"""The drift study's picture (``flapmav drift``): the lateral drift against the target's
bearing, a panel per side and distance, a line per controller and vehicle."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..study.drift import SIDES, VEHICLES
from . import pyplot

_COLOURS = {"mim": "tab:blue", "scfm": "tab:orange"}
_STYLES = {"nominal": "-", "moved-com": "--"}


def plot_drift(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Drift (m) against bearing (°): rows of panels per side, columns per distance; solid
    lines the nominal vehicle, dashed the moved CoM; a cross marks a flight that lost
    control."""
    plt = pyplot()
    sides = [s for s in SIDES if any(r["side"] == s for r in rows)]
    distances = sorted({r["distance_m"] for r in rows})
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    vehicles = [v for v in VEHICLES if any(r["vehicle"] == v for r in rows)]
    fig, axes = plt.subplots(
        len(sides),
        len(distances),
        figsize=(3.6 * len(distances), 3.2 * len(sides)),
        squeeze=False,
        sharey=True,
        constrained_layout=True,
    )
    for i, side in enumerate(sides):
        for j, d in enumerate(distances):
            ax = axes[i, j]
            for v in vehicles:
                for c in controllers:
                    mine = sorted(
                        (
                            r
                            for r in rows
                            if (r["side"], r["distance_m"], r["vehicle"], r["controller"]) == (side, d, v, c)
                        ),
                        key=lambda r: r["bearing_deg"],
                    )
                    if not mine:
                        continue
                    b = [r["bearing_deg"] for r in mine]
                    ax.plot(
                        b,
                        [r["drift_m"] for r in mine],
                        _STYLES.get(v, ":"),
                        marker="o",
                        color=_COLOURS.get(c),
                        label=f"{c.upper()}, {v}",
                    )
                    lost = [r for r in mine if r["lost_control"]]
                    ax.plot([r["bearing_deg"] for r in lost], [r["drift_m"] for r in lost], "kx", ms=9)
            ax.set(title=f"{side}, {d:g} m", xlabel="bearing off the heading (°)")
            ax.set_xticks(sorted({r["bearing_deg"] for r in rows}))
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("lateral drift (m)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Drift while turning to a target (thesis steering, no roll loop; x: lost control)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
