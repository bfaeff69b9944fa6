"""The picture of one flight: the thesis's panels (MODEL.md §7)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..envs.policies import ACTUATION
from . import pyplot

if TYPE_CHECKING:
    from ..study.flight import Flight


def plot_flight(flight: Flight, path: str | Path) -> Path:
    """The thesis's panels of one flight: X and Z against their references, the thrust
    command (psi0 or delta), the lift command (k_rot or omega), body pitch, beta_phi and
    energy."""
    path = Path(path)
    plt = pyplot()
    h = flight.history
    t = h["t_s"]
    deg = 180.0 / math.pi
    impedance = ACTUATION[flight.controller] == "impedance"  # else the stroke carries the commands
    fig, axes = plt.subplots(4, 2, figsize=(12, 10), constrained_layout=True)
    ax = axes.ravel()
    ax[0].plot(t, h["x_m"], label="X")
    ax[0].plot(t, h["x_ref_m"], "k--", lw=1, label="X ref")
    ax[0].set_ylabel("X (m)")
    ax[1].plot(t, h["z_m"], label="Z")
    ax[1].plot(t, h["z_ref_m"], "k--", lw=1, label="Z ref")
    ax[1].set_ylabel("Z (m)")
    # A flight off the sagittal plane (steering) shows both wings and a top view.
    lateral = bool(np.ptp(h["y_ref_m"]) > 0 or np.ptp(h["y_m"]) > 1e-3)
    if impedance:
        ax[2].plot(t, h["cmd_psi0_r"] * deg, label="command, right" if lateral else "command")
        ax[2].plot(t, h["psi0_r"] * deg, label="filtered, right" if lateral else "filtered")
        if lateral:
            ax[2].plot(t, h["cmd_psi0_l"] * deg, label="command, left")
        ax[2].set_ylabel("psi0 (deg)")
        ax[3].semilogy(t, h["cmd_krot_r"], label="command")
        ax[3].semilogy(t, h["krot_r"], label="filtered")
        ax[3].set_ylabel("k_rot (N m/rad)")
    else:
        ax[2].plot(t, h["cmd_split_r"], label="delta, right" if lateral else "delta")
        if lateral:
            ax[2].plot(t, h["cmd_split_l"], label="delta, left")
        ax[2].set_ylabel("split delta")
        ax[3].plot(t, h["cmd_omega"] / (2 * math.pi), label="omega / 2 pi")
        ax[3].set_ylabel("stroke frequency (Hz)")
    ax[4].plot(t, h["pitch"] * deg)
    ax[4].set_ylabel("body pitch (deg, + nose down)")
    ax[5].plot(t, h["cmd_bias"] * deg, label="command")
    ax[5].plot(t, h["bias"] * deg, label="filtered")
    ax[5].set_ylabel("stroke bias beta_phi (deg)")
    ax[6].plot(t, h["energy_J"])
    ax[6].set_ylabel("cumulative energy (J)")
    up = "y" if lateral else "z"
    ax[7].plot(h["x_m"], h[f"{up}_m"], label="flown")
    ax[7].plot(h["x_ref_m"], h[f"{up}_ref_m"], "k--", lw=1, label="reference")
    ax[7].set_xlabel("X (m)")
    ax[7].set_ylabel(f"{up.upper()} (m)" + (", seen from above" if lateral else ""))
    if lateral:
        ax[7].set_aspect("equal", adjustable="datalim")
    for a in ax[:7]:
        a.grid(alpha=0.3)
    for a in (ax[0], ax[1], ax[2], ax[3], ax[5], ax[7]):
        a.legend(fontsize=8)
    ax[6].set_xlabel("t (s)")
    r = flight.report()
    title = (
        f"{flight.maneuver}, {flight.controller.upper()}: E = {r['energy_J']:.2f} J, "
        f"RMS error {r['rms_error_m']:.3g} m, max {r['max_error_m']:.3g} m"
    )
    if r["lost_control"]:
        title += f" - LOST CONTROL at {r['lost_control_time_s']:.2f} s ({r['lost_control_reason']})"
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
