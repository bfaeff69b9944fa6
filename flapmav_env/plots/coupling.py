"""The decoupling study's pictures (``flapmav coupling``): the four correlation surfaces
over (f_K, f_Ψ), one row per averaging, as in the thesis's Fig. 5.10."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..study.coupling import AVERAGINGS, SURFACES
from . import pyplot

_TITLES = {
    "r_lift_ideal": "lift: r(ideal, overall)",
    "r_lift_disturbance": "lift: r(disturbance, overall)",
    "r_thrust_ideal": "thrust: r(ideal, overall)",
    "r_thrust_disturbance": "thrust: r(disturbance, overall)",
}


def plot_surfaces(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Heatmaps of the four correlations over f_K (x) and f_Ψ (y), per averaging."""
    plt = pyplot()
    averagings = [a for a in AVERAGINGS if any(r["averaging"] == a for r in rows)]
    fig, axes = plt.subplots(
        len(averagings),
        len(SURFACES),
        figsize=(4.2 * len(SURFACES), 3.8 * len(averagings)),
        squeeze=False,
        constrained_layout=True,
    )
    for i, averaging in enumerate(averagings):
        mine = [r for r in rows if r["averaging"] == averaging]
        fk = np.array(sorted({r["f_k_hz"] for r in mine}))
        fp = np.array(sorted({r["f_psi_hz"] for r in mine}))
        at = {(r["f_k_hz"], r["f_psi_hz"]): r for r in mine}
        for j, (column, _, _) in enumerate(SURFACES):
            z = np.array([[at[(a, b)][column] for a in fk] for b in fp])
            mesh = axes[i, j].pcolormesh(fk, fp, z, shading="nearest", cmap="RdBu_r", vmin=-1, vmax=1)
            axes[i, j].set(xlabel="f_K (Hz)", ylabel="f_Ψ (Hz)", title=f"{_TITLES[column]} ({averaging})")
            fig.colorbar(mesh, ax=axes[i, j])
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
