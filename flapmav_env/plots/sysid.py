"""The Bode plots of the identified wing (``flapmav sysid``), in the thesis's layout
(Figs. 5.7-5.9): magnitude over phase for each channel, the estimates as points (their
coherence as the colour's strength) and the fitted model as a line, with the impedance
filter in the loop and bypassed side by side."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..study.sysid import CHANNELS
from . import pyplot

_TITLES = {
    "G_ZK": "G_ZK: δK → lift",
    "G_XPsi": "G_XΨ: ψ0 → thrust",
    "dZ_Psi": "ΔZ_Ψ: ψ0 → lift",
    "dX_K": "ΔX_K: δK → thrust",
}
_COLOURS = {"on": "C0", "bypassed": "C3"}


def _model(m: dict[str, Any], f: np.ndarray) -> np.ndarray:
    s = 2j * math.pi * f
    return (m["gain_bw"] + m["rate_gain_bw_s"] * s) / (m["tau_s"] * s + 1)


def _phase(g: np.ndarray) -> np.ndarray:
    """The phase (deg) unwrapped along frequency, a negative gain drawn near +180 deg
    whichever side of the cut it starts on (the CSV keeps the principal value)."""
    ph = np.degrees(np.unwrap(np.angle(g)))
    return ph + 360.0 if ph[0] < -135.0 else ph


def plot_bode(lines: Sequence[dict[str, Any]], models: Sequence[dict[str, Any]], path: Path) -> Path:
    """Magnitude (dB of bw per unit input) and phase (deg) of the four channels."""
    plt = pyplot()
    fig, axes = plt.subplots(2, len(CHANNELS), figsize=(4.2 * len(CHANNELS), 6.4), sharex=True, constrained_layout=True)
    for col, (channel, _, _) in enumerate(CHANNELS):
        mag, ph = axes[0, col], axes[1, col]
        for filt in ("on", "bypassed"):
            rows = [r for r in lines if r["channel"] == channel and r["filter"] == filt]
            if not rows:
                continue
            f = np.array([r["frequency_hz"] for r in rows])
            colour = _COLOURS[filt]
            mag.scatter(f, [r["magnitude_db"] for r in rows], s=14, color=colour, label=f"filter {filt}")
            ph.scatter(f, _phase(np.array([r["real_bw"] + 1j * r["imag_bw"] for r in rows])), s=14, color=colour)
            model = next(m for m in models if m["channel"] == channel and m["filter"] == filt)
            fine = np.geomspace(f.min(), f.max(), 200)
            g = _model(model, fine)
            mag.plot(fine, 20 * np.log10(np.abs(g)), color=colour, lw=1)
            ph.plot(fine, _phase(g), color=colour, lw=1)
        mag.set(title=_TITLES[channel], ylabel="magnitude (dB, bw per unit)", xscale="log")
        ph.set(xlabel="frequency (Hz)", ylabel="phase (deg)", xscale="log")
        for ax in (mag, ph):
            ax.grid(alpha=0.3, which="both")
        mag.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
