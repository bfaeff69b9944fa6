"""Flights of the baseline controllers (MODEL.md §6, §7): fly, summarise, save as CSV, and
the benchmark of every maneuver with both controllers as table rows (data only; the
pictures are in :mod:`flapmav_env.plots.flight` and :mod:`flapmav_env.plots.bench`).

``fly`` returns a :class:`Flight`: its ``summary`` (the figures of §7) and its
``history``, one row per stroke cycle, sampled at the start of the cycle together with
the command the controller gave for it. History columns (SI, angles in rad):

=================  ===========================================================
t                  time (s)
x, y, z            position of the centre of mass, world axes (m)
x_ref, y_ref, ...  the reference position (m)
vx, vy, vz         mean velocity over the last cycle, world axes (m/s)
roll, pitch, yaw   attitude, intrinsic X-Y'-Z'' (rad); positive pitch is nose down
rate_x, ...        body angular velocity at the sample (rad/s)
cmd_omega          stroke angular frequency command (rad/s)
cmd_bias           stroke bias command (rad); ``bias`` is its filtered value
cmd_krot_r, _l     stiffness command per wing (N*m/rad); ``krot_r``, ``krot_l`` filtered
cmd_psi0_r, _l     spring equilibrium command per wing (rad); ``psi0_r``, ``psi0_l`` filtered
cmd_split_r, _l    split-cycle fraction per wing
energy             cumulative energy E_IM (J); ``energy_stroke``, ``energy_impedance``
=================  ===========================================================

``fly_all`` flies every maneuver with both controllers (``flapmav bench``);
``table_rows`` and ``markdown_table`` make its tables (columns ``TABLE_COLUMNS``).
"""

from __future__ import annotations

import csv
import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _core

CONTROLLERS = ("mim", "scfm")
MANEUVERS: tuple[str, ...] = tuple(_core.MANEUVERS)

# CSV columns: (header, history key, scale). Angles are written in degrees.
_DEG = 180.0 / math.pi
CSV_COLUMNS: tuple[tuple[str, str, float], ...] = (
    ("t_s", "t", 1.0),
    ("x_m", "x", 1.0),
    ("y_m", "y", 1.0),
    ("z_m", "z", 1.0),
    ("x_ref_m", "x_ref", 1.0),
    ("y_ref_m", "y_ref", 1.0),
    ("z_ref_m", "z_ref", 1.0),
    ("vx_mps", "vx", 1.0),
    ("vy_mps", "vy", 1.0),
    ("vz_mps", "vz", 1.0),
    ("roll_deg", "roll", _DEG),
    ("pitch_deg", "pitch", _DEG),
    ("yaw_deg", "yaw", _DEG),
    ("cmd_krot_r_Nm_per_rad", "cmd_krot_r", 1.0),
    ("cmd_krot_l_Nm_per_rad", "cmd_krot_l", 1.0),
    ("cmd_psi0_r_deg", "cmd_psi0_r", _DEG),
    ("cmd_psi0_l_deg", "cmd_psi0_l", _DEG),
    ("cmd_bias_deg", "cmd_bias", _DEG),
    ("cmd_omega_rad_per_s", "cmd_omega", 1.0),
    ("cmd_split_r", "cmd_split_r", 1.0),
    ("cmd_split_l", "cmd_split_l", 1.0),
    ("krot_r_Nm_per_rad", "krot_r", 1.0),
    ("krot_l_Nm_per_rad", "krot_l", 1.0),
    ("psi0_r_deg", "psi0_r", _DEG),
    ("psi0_l_deg", "psi0_l", _DEG),
    ("bias_deg", "bias", _DEG),
    ("energy_J", "energy", 1.0),
    ("energy_stroke_J", "energy_stroke", 1.0),
    ("energy_impedance_J", "energy_impedance", 1.0),
)


def gains_json(gains: str | Path | dict[str, Any] | None) -> str | None:
    """A flight config (a TOML file, a dict, or None for the default) as the core's JSON."""
    if gains is None:
        return None
    if isinstance(gains, dict):
        return json.dumps(gains)
    return _core.load_flight_config_json(Path(gains))


def default_flight_config() -> dict[str, Any]:
    """The shipped gains and limits (rust/flapmav-core/config/flight.toml) as a dict."""
    result: dict[str, Any] = json.loads(_core.default_flight_config_json())
    return result


@dataclass
class Flight:
    """One flight: which, its summary (§7 figures) and its per-cycle history."""

    controller: str
    maneuver: str
    summary: dict[str, Any]
    history: dict[str, np.ndarray] = field(repr=False)

    @property
    def lost_control(self) -> bool:
        return self.summary["lost_control"] is not None

    def report(self) -> dict[str, Any]:
        """The summary with units in its keys, as ``flapmav fly --json`` prints it."""
        s = self.summary
        lost = s["lost_control"]
        return {
            "controller": self.controller,
            "maneuver": self.maneuver,
            "energy_J": s["energy"],
            "energy_stroke_J": s["energy_stroke"],
            "mean_power_W": s["mean_power"],
            "duration_s": s["duration"],
            "rms_error_m": s["rms_error"],
            "max_error_m": s["max_error"],
            "final_speed_mps": s["final_speed"],
            "lost_control": lost is not None,
            "lost_control_reason": None if lost is None else lost["reason"],
            "lost_control_time_s": None if lost is None else lost["time"],
        }

    def write_csv(self, path: str | Path) -> Path:
        """The full time history, one row per stroke cycle, units in the header."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow([name for name, _, _ in CSV_COLUMNS])
            columns = [self.history[key] * scale for _, key, scale in CSV_COLUMNS]
            for row in zip(*columns):
                w.writerow([f"{v:.9g}" for v in row])
        return path


def fly(
    controller: str,
    maneuver: str,
    *,
    duration: float | None = None,
    params: _core.Params | None = None,
    gains: str | Path | dict[str, Any] | None = None,
) -> Flight:
    """Fly ``maneuver`` (a name of ``MANEUVERS`` or a waypoint ``.toml``/``.csv`` file) with
    ``controller`` ("mim" or "scfm"). ``duration`` (s) defaults to the maneuver's;
    ``gains`` is a flight config file, a dict like :func:`default_flight_config`, or None."""
    summary, history = _core.fly(
        controller, str(maneuver), duration=duration, params=params, gains_json=gains_json(gains)
    )
    return Flight(controller, Path(maneuver).stem if str(maneuver).endswith((".toml", ".csv")) else maneuver, summary, history)


# The columns of the benchmark table (``energy_per_maneuver.csv``), one row per flight.
TABLE_COLUMNS = (
    "maneuver",
    "controller",
    "energy_J",
    "mean_power_W",
    "duration_s",
    "rms_error_m",
    "max_error_m",
    "lost_control",
    "lost_control_reason",
)


def fly_all(
    *,
    params: _core.Params | None = None,
    gains: str | Path | None = None,
    maneuvers: tuple[str, ...] = MANEUVERS,
    progress: bool = True,
    workers: int | None = None,
) -> list[Flight]:
    """Flies every maneuver with both controllers, in parallel threads (the flights release
    the GIL), in the order maneuver by maneuver, MIM then SCFM."""
    from tqdm import tqdm

    jobs = [(m, c) for m in maneuvers for c in CONTROLLERS]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    with ThreadPoolExecutor(workers) as pool, tqdm(total=len(jobs), desc="bench", unit="flight", disable=not progress) as bar:
        futures = [pool.submit(fly, c, m, params=params, gains=gains) for m, c in jobs]
        flights = []
        for f in futures:
            flights.append(f.result())
            bar.update()
    return flights


def table_rows(flights: list[Flight]) -> list[dict[str, Any]]:
    """One table row per flight."""
    return [{k: f.report()[k] for k in TABLE_COLUMNS} for f in flights]


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The benchmark as Markdown: the per-run table, then MIM against SCFM side by side."""
    lines = [
        "| maneuver | controller | energy (J) | mean power (W) | RMS error (m) | max error (m) | lost control |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lost = f"yes: {r['lost_control_reason']}" if r["lost_control"] else "no"
        lines.append(
            f"| {r['maneuver']} | {r['controller'].upper()} | {r['energy_J']:.3f} | {r['mean_power_W']:.3f} "
            f"| {r['rms_error_m']:.4f} | {r['max_error_m']:.4f} | {lost} |"
        )
    lines += ["", "| maneuver | E MIM (J) | E SCFM (J) | MIM saves |", "|---|---:|---:|---:|"]
    for m in dict.fromkeys(r["maneuver"] for r in rows):
        by = {r["controller"]: r for r in rows if r["maneuver"] == m}
        if {"mim", "scfm"} <= set(by):
            e_mim, e_scfm = by["mim"]["energy_J"], by["scfm"]["energy_J"]
            saving = f"{(1 - e_mim / e_scfm) * 100:+.1f} %" if e_scfm > 0 and math.isfinite(e_mim) else "n/a"
            lines.append(f"| {m} | {e_mim:.3f} | {e_scfm:.3f} | {saving} |")
    return "\n".join(lines) + "\n"
