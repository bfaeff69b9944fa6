"""Flights of the baseline controllers (MODEL.md §6, §7): fly, summarise, save as CSV, and
the benchmark of every maneuver with both controllers as table rows (data only; the
pictures are in :mod:`flapmav_env.plots.flight` and :mod:`flapmav_env.plots.bench`).

``fly`` returns a :class:`Flight`: its ``summary`` (the figures of §7) and its
``history``, one row per stroke cycle, sampled at the start of the cycle together with
the command the controller gave for it. The history's columns are the core's
(``flapmav_env._core.LOG_COLUMNS``; SI, angles in rad):

==================  =======  ==============================================================
column              unit     meaning
==================  =======  ==============================================================
t_s                 s        time
x_m                 m        position of the centre of mass, world X
y_m                 m        world Y
z_m                 m        world Z
x_ref_m             m        the reference position, X
y_ref_m             m        the reference position, Y
z_ref_m             m        the reference position, Z
vx_mps              m/s      mean velocity over the last cycle, world X
vy_mps              m/s      mean velocity, world Y
vz_mps              m/s      mean velocity, world Z
roll                rad      attitude, intrinsic X-Y'-Z''
pitch               rad      positive nose down
yaw                 rad      yaw
rate_x              rad/s    body angular velocity at the sample, x
rate_y              rad/s    body angular velocity, y
rate_z              rad/s    body angular velocity, z
cmd_omega           rad/s    stroke angular frequency command
cmd_bias            rad      stroke bias command
cmd_krot_r          N*m/rad  stiffness command, right wing
cmd_krot_l          N*m/rad  stiffness command, left wing
cmd_psi0_r          rad      spring equilibrium command, right wing
cmd_psi0_l          rad      spring equilibrium command, left wing
cmd_split_r         1        split-cycle fraction, right wing
cmd_split_l         1        split-cycle fraction, left wing
krot_r              N*m/rad  filtered stiffness, right wing
krot_l              N*m/rad  filtered stiffness, left wing
psi0_r              rad      filtered spring equilibrium, right wing
psi0_l              rad      filtered spring equilibrium, left wing
bias                rad      filtered stroke bias
energy_J            J        cumulative energy E_IM (§4)
energy_stroke_J     J        its stroke part
energy_impedance_J  J        its impedance part
energy_pitch_J      J        E_psi so far, an active pitch actuator's (§4; not in energy_J)
==================  =======  ==============================================================

``Flight.write_csv`` writes them with their units in the header: angles in degrees
(``roll_deg``), the other units spelled out where a name does not carry them
(``cmd_krot_r_Nm_per_rad``).

``fly_all`` flies every maneuver with both controllers (``flapmav bench``);
``table_rows`` and ``markdown_table`` make its tables (columns ``TABLE_COLUMNS``). Every
flight lasts exactly its duration: where the duration falls inside a stroke cycle, the
last cycle is cut short there (``flapmav_core::flight::fly_from``).

Two more tables come from the same command: ``turn_row`` (the ``turn`` maneuver's lateral
drift, time to reach the target and energy; ``TURN_COLUMNS``) and ``fast_flight_row``
(what forward flight reaches, used with ``airflow = "relative"``; ``FAST_COLUMNS``).
"""

from __future__ import annotations

import csv
import math
import os
import warnings
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs import policies
from ..envs.config import FlightConfig, Params, default_flight_config, flight_config, rst_table  # noqa: F401 (default_flight_config: its old home)

#: The baseline controllers (the core's controller table), as the policies name them.
CONTROLLERS: tuple[str, ...] = policies.CONTROLLERS
MANEUVERS: tuple[str, ...] = tuple(_core.MANEUVERS)
HISTORY_COLUMNS: tuple[str, ...] = tuple(c["name"] for c in _core.LOG_COLUMNS)

# How the CSV shows a unit that the column's name does not carry: (suffix, scale).
_CSV_UNITS = {"rad": ("_deg", 180.0 / math.pi), "rad/s": ("_rad_per_s", 1.0), "N*m/rad": ("_Nm_per_rad", 1.0)}
#: The CSV's columns: (header, history column, scale).
CSV_COLUMNS: tuple[tuple[str, str, float], ...] = tuple(
    (c["name"] + _CSV_UNITS.get(c["unit"], ("", 1.0))[0], c["name"], _CSV_UNITS.get(c["unit"], ("", 1.0))[1])
    for c in _core.LOG_COLUMNS
)


def history_table() -> str:
    """The history's columns as a table: name, unit and meaning."""
    return rst_table(("column", "unit", "meaning"), [(c["name"], c["unit"], c["doc"]) for c in _core.LOG_COLUMNS])


@dataclass
class Flight:
    """One flight: which, its summary (§7 figures) and its per-cycle history."""

    controller: str
    maneuver: str
    summary: dict[str, Any]
    history: dict[str, np.ndarray] = field(repr=False)

    @property
    def lost_control(self) -> bool:
        return bool(self.summary["lost_control"])

    def report(self) -> dict[str, Any]:
        """Which flight, and its summary, as ``flapmav fly --json`` prints it."""
        return {"controller": self.controller, "maneuver": self.maneuver, **self.summary}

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
    maneuver: str | Path,
    *,
    duration_s: float | None = None,
    params: Params | None = None,
    gains: str | Path | Mapping[str, Any] | FlightConfig | None = None,
    **deprecated: Any,
) -> Flight:
    """Fly ``maneuver`` (a name of ``MANEUVERS`` or a waypoint ``.toml``/``.csv`` file) with
    ``controller`` (one of ``CONTROLLERS``). ``duration_s`` defaults to the maneuver's;
    ``gains`` is a flight config file, a dict like :func:`default_flight_config`, a
    :class:`FlightConfig`, or None. (``duration`` is the old name of ``duration_s``.)"""
    if deprecated:
        if set(deprecated) != {"duration"}:
            raise TypeError(f"fly() got unexpected keyword argument(s) {sorted(set(deprecated) - {'duration'})}")
        warnings.warn("fly(duration=...) is now fly(duration_s=...)", DeprecationWarning, stacklevel=2)
        duration_s = deprecated["duration"]
    name, summary, history = _core.fly(
        controller, str(maneuver), duration_s=duration_s, params=params, flight=flight_config(gains), record=True
    )
    return Flight(controller, name, summary, history)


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
    params: Params | None = None,
    gains: str | Path | Mapping[str, Any] | FlightConfig | None = None,
    maneuvers: tuple[str, ...] = MANEUVERS,
    progress: bool = True,
    workers: int | None = None,
) -> list[Flight]:
    """Flies every maneuver with both controllers, in parallel threads (the flights release
    the GIL), in the order maneuver by maneuver, MIM then SCFM."""
    from tqdm import tqdm

    jobs = [(m, c) for m in maneuvers for c in CONTROLLERS]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    with (
        ThreadPoolExecutor(workers) as pool,
        tqdm(total=len(jobs), desc="bench", unit="flight", disable=not progress) as bar,
    ):
        futures = [pool.submit(fly, c, m, params=params, gains=gains) for m, c in jobs]
        flights = []
        for f in futures:
            flights.append(f.result())
            bar.update()
    return flights


#: A turn has reached its target once within this horizontal distance of it (m).
REACHED_M = 0.1

#: MIM's roll loop (``flapmav_core::control``, off in the default flight config, not in the
#: thesis): the ``[steer]`` values with which the turn table also flies MIM.
ROLL_LOOP = {"mim_roll_dk": 5.0, "mim_lateral": [0.4, 0.3]}


def with_roll_loop(gains: str | Path | Mapping[str, Any] | FlightConfig | None = None) -> FlightConfig:
    """``gains`` (see :func:`fly`) with MIM's roll loop on (``ROLL_LOOP``)."""
    base = flight_config(gains)
    config = (base if base is not None else FlightConfig()).to_dict()
    config["steer"].update(ROLL_LOOP)
    return FlightConfig(**config)


#: The columns of the turn table, one row per controller.
TURN_COLUMNS = (
    "controller",
    "variant",
    "drift_m",
    "closest_m",
    "reach_time_s",
    "final_distance_m",
    "heading_change_deg",
    "energy_J",
    "lost_control",
)


def turn_row(flight: Flight, variant: str = "thesis") -> dict[str, Any]:
    """The figures of a flight to a point off its heading (the ``turn`` maneuver), from its
    history (cycle starts): the largest lateral drift from the straight line between the
    start and the target, the closest horizontal approach to the target, the first time
    within ``REACHED_M`` of it (None if never), the distance at the end, how far the
    heading turned, and the energy. The target is where the reference ends."""
    h = flight.history
    x, y = h["x_m"], h["y_m"]
    start = np.array([h["x_ref_m"][0], h["y_ref_m"][0]])
    target = np.array([h["x_ref_m"][-1], h["y_ref_m"][-1]])
    along = (target - start) / np.linalg.norm(target - start)
    rel = np.stack([x - start[0], y - start[1]], axis=1)
    drift = np.abs(rel[:, 0] * along[1] - rel[:, 1] * along[0])
    distance = np.hypot(x - target[0], y - target[1])
    reached = np.flatnonzero(distance < REACHED_M)
    yaw = np.unwrap(h["yaw"])
    return {
        "controller": flight.controller,
        "variant": variant,
        "drift_m": float(drift.max()),
        "closest_m": float(distance.min()),
        "reach_time_s": float(h["t_s"][reached[0]]) if reached.size else None,
        "final_distance_m": float(distance[-1]),
        "heading_change_deg": float(np.degrees(yaw[-1] - yaw[0])),
        "energy_J": float(flight.summary["energy_J"]),
        "lost_control": flight.lost_control,
    }


def turn_markdown(rows: list[dict[str, Any]]) -> str:
    """The turn table as Markdown."""
    lines = [
        f"| controller | steering | lateral drift (m) | closest approach (m) | reached within {REACHED_M} m at (s) "
        "| distance at the end (m) | heading change (°) | energy (J) | lost control |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        reach = f"{r['reach_time_s']:.2f}" if r["reach_time_s"] is not None else "not reached"
        lines.append(
            f"| {r['controller'].upper()} | {r['variant']} | {r['drift_m']:.2f} | {r['closest_m']:.2f} | {reach} "
            f"| {r['final_distance_m']:.2f} | {r['heading_change_deg']:.0f} | {r['energy_J']:.3f} "
            f"| {'yes' if r['lost_control'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"


#: The columns of the fast-flight table, one row per controller.
FAST_COLUMNS = (
    "controller",
    "airflow",
    "top_speed_mps",
    "final_speed_mps",
    "energy_J",
    "duration_s",
    "lost_control",
    "lost_control_reason",
)


def fast_flight_row(flight: Flight, airflow: str) -> dict[str, Any]:
    """What a forward flight reached: its top speed and its speed over the last 5 s (means
    over stroke cycles, world X), and its energy."""
    h = flight.history
    t, vx = h["t_s"], h["vx_mps"]
    tail = t >= t[-1] - 5.0
    return {
        "controller": flight.controller,
        "airflow": airflow,
        "top_speed_mps": float(vx.max()),
        "final_speed_mps": float(vx[tail].mean()),
        "energy_J": float(flight.summary["energy_J"]),
        "duration_s": float(flight.summary["duration_s"]),
        "lost_control": flight.lost_control,
        "lost_control_reason": flight.summary["lost_control_reason"],
    }


def _lost(row: dict[str, Any]) -> str:
    """A table row's lost-control cell: "no", or "yes: " and why."""
    return f"yes: {row['lost_control_reason']}" if row["lost_control"] else "no"


def fast_markdown(rows: list[dict[str, Any]]) -> str:
    """The fast-flight table as Markdown."""
    lines = [
        "| controller | airflow | top speed (m/s) | speed over the last 5 s (m/s) | energy (J) | time (s) | lost control |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['controller'].upper()} | {r['airflow']} | {r['top_speed_mps']:.2f} | {r['final_speed_mps']:.2f} "
            f"| {r['energy_J']:.3f} | {r['duration_s']:.2f} | {_lost(r)} |"
        )
    return "\n".join(lines) + "\n"


#: The columns of ``active_pitch.csv``: per maneuver, SCFM's stroke energy, the energy an
#: active pitch actuator would add to reproduce its wings' pitch profiles (E_psi, MODEL.md
#: §4; thesis §6.4, eq. 6.13), and MIM's energy beside them.
ACTIVE_PITCH_COLUMNS = (
    "maneuver",
    "scfm_stroke_J",
    "scfm_pitch_J",
    "pitch_share",
    "scfm_active_J",
    "mim_J",
    "mim_saves_vs_active",
)


def active_pitch_rows(flights: list[Flight]) -> list[dict[str, Any]]:
    """One row per maneuver flown by both controllers: what SCFM would spend with an active
    pitch actuator in place of its springs (E_stroke + E_psi), beside MIM's E_IM. Where a
    flight lost control its energies are those of the shorter flight (the row says so in
    ``mim_saves_vs_active``: None)."""
    rows = []
    for m in dict.fromkeys(f.maneuver for f in flights):
        by = {f.controller: f for f in flights if f.maneuver == m}
        if not {"mim", "scfm"} <= set(by):
            continue
        s, mim = by["scfm"].summary, by["mim"].summary
        active = s["energy_stroke_J"] + s["energy_pitch_J"]
        lost = s["lost_control"] or mim["lost_control"]
        rows.append(
            {
                "maneuver": m,
                "scfm_stroke_J": s["energy_stroke_J"],
                "scfm_pitch_J": s["energy_pitch_J"],
                "pitch_share": s["energy_pitch_J"] / s["energy_stroke_J"] if s["energy_stroke_J"] > 0 else None,
                "scfm_active_J": active,
                "mim_J": mim["energy_J"],
                "mim_saves_vs_active": None if lost or active <= 0 else 1 - mim["energy_J"] / active,
            }
        )
    return rows


def active_pitch_markdown(rows: list[dict[str, Any]]) -> str:
    """The active-pitch comparison as Markdown."""
    lines = [
        "| maneuver | SCFM E_stroke (J) | E_ψ, active pitch (J) | E_ψ / E_stroke | SCFM + active pitch (J) | MIM E_IM (J) | MIM saves |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        share = "—" if r["pitch_share"] is None else f"{100 * r['pitch_share']:.1f} %"
        saves = "n/a (lost control)" if r["mim_saves_vs_active"] is None else f"{100 * r['mim_saves_vs_active']:+.1f} %"
        lines.append(
            f"| {r['maneuver']} | {r['scfm_stroke_J']:.3f} | {r['scfm_pitch_J']:.3f} | {share} | {r['scfm_active_J']:.3f} | {r['mim_J']:.3f} | {saves} |"
        )
    lines += [
        "",
        "E_ψ = Σ ∫ |τ_ψ ψ̇| dt over both wings, with τ_ψ = −k_rot (ψ − ψ0): the torque that, with the spring removed and the "
        "aerodynamic and inertial torques kept, moves the wing through the same pitch profile (MODEL.md §4; thesis §6.4, eq. 6.13). "
        "Negative work is not recovered.",
    ]
    return "\n".join(lines) + "\n"


#: The readings of the active-pitch energy (the core's ``PitchReadings``, MODEL.md §4), in
#: the order the table shows them, with what each counts: the thesis's eq. 6.13 calls
#: tau_psi = tau_ext the active torque without saying which torques it holds or how
#: negative work counts, so :func:`pitch_reading_rows` gives each reading's mean power.
PITCH_READINGS = (
    ("spring_J", "spring |τ ψ̇| (E_ψ)"),
    ("spring_positive_J", "spring, positive work only"),
    ("spring_net_J", "spring, net (negative work recovered)"),
    ("spring_damper_J", "spring and damper |τ ψ̇|"),
    ("aero_J", "aerodynamic |τ ψ̇|"),
    ("inertial_J", "inertial |J ψ̈ ψ̇|"),
    ("aero_inertial_J", "aerodynamic and inertial, apart"),
)

#: The columns of ``active_pitch_readings.csv``.
PITCH_READING_COLUMNS = ("maneuver", "controller", "duration_s", *(f"{k[:-2]}_W" for k, _ in PITCH_READINGS))


def pitch_reading_rows(flights: list[Flight]) -> list[dict[str, Any]]:
    """One row per flight that kept control: the mean power (W) of each reading of the
    active-pitch energy over it (:data:`PITCH_READINGS`; the aerodynamic and inertial
    parts apart are the sum of their two magnitudes)."""
    rows = []
    for f in flights:
        s = f.summary
        if s["lost_control"] or s["duration_s"] <= 0:
            continue
        r = dict(s["pitch_readings"])
        r["aero_inertial_J"] = r["aero_J"] + r["inertial_J"]
        row: dict[str, Any] = {"maneuver": f.maneuver, "controller": f.controller, "duration_s": s["duration_s"]}
        row.update({f"{k[:-2]}_W": r[k] / s["duration_s"] for k, _ in PITCH_READINGS})
        rows.append(row)
    return rows


def pitch_reading_cells(row: dict[str, Any]) -> str:
    """A row's mean powers (W) in the order of :data:`PITCH_READINGS`, as Markdown cells."""
    return " | ".join(f"{row[f'{k[:-2]}_W']:.4f}".replace("-0.0000", "0.0000") for k, _ in PITCH_READINGS)


def pitch_reading_markdown(rows: list[dict[str, Any]]) -> str:
    """The readings of the active-pitch energy as Markdown: mean powers in W."""
    lines = [
        "| maneuver | controller | " + " | ".join(f"{name} (W)" for _, name in PITCH_READINGS) + " |",
        "|---|---|" + "---:|" * len(PITCH_READINGS),
    ]
    for r in rows:
        lines.append(f"| {r['maneuver']} | {r['controller'].upper()} | {pitch_reading_cells(r)} |")
    lines += [
        "",
        "Mean power over the flight, both wings, of each reading of an active pitch actuator's power along the wings' "
        "passive pitch motion (MODEL.md §2.4, §4): the torque of the spring (E_ψ, the default), of the spring and the "
        "damper, of the air (τ_aero = J_ψ ψ̈ + b_ψ ψ̇ + k_rot (ψ − ψ0)) and of the wing's inertia, each times ψ̇ and counted "
        "by magnitude unless the row says otherwise.",
    ]
    return "\n".join(lines) + "\n"


def table_rows(flights: list[Flight]) -> list[dict[str, Any]]:
    """One table row per flight."""
    return [{k: f.report()[k] for k in TABLE_COLUMNS} for f in flights]


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The benchmark as Markdown: the per-run table, then MIM against SCFM side by side."""
    lines = [
        "| maneuver | controller | time (s) | energy (J) | mean power (W) | RMS error (m) | max error (m) | lost control |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['maneuver']} | {r['controller'].upper()} | {r['duration_s']:.3f} | {r['energy_J']:.3f} "
            f"| {r['mean_power_W']:.3f} | {r['rms_error_m']:.4f} | {r['max_error_m']:.4f} | {_lost(r)} |"
        )
    lines += ["", "| maneuver | E MIM (J) | E SCFM (J) | MIM saves |", "|---|---:|---:|---:|"]
    for m in dict.fromkeys(r["maneuver"] for r in rows):
        by = {r["controller"]: r for r in rows if r["maneuver"] == m}
        if {"mim", "scfm"} <= set(by):
            e_mim, e_scfm = by["mim"]["energy_J"], by["scfm"]["energy_J"]
            saving = f"{(1 - e_mim / e_scfm) * 100:+.1f} %" if e_scfm > 0 and math.isfinite(e_mim) else "n/a"
            lines.append(f"| {m} | {e_mim:.3f} | {e_scfm:.3f} | {saving} |")
    lines += ["", "Both flights of a maneuver last exactly the same simulated time (the time column)."]
    return "\n".join(lines) + "\n"


#: The columns of ``takeoff_phases.csv``: per controller, the climb and the descent of the
#: ``takeoff-descent`` maneuver (times from the reference, :func:`reference_phases`), the
#: energy E_IM (MODEL.md §4) and mean power over each, and the mean power over the whole
#: maneuver (thesis §6.3.5 gives the mean power during the climb and during the descent).
PHASE_COLUMNS = (
    "controller",
    "climb_start_s",
    "climb_end_s",
    "climb_energy_J",
    "climb_mean_power_W",
    "descent_start_s",
    "descent_end_s",
    "descent_energy_J",
    "descent_mean_power_W",
    "maneuver_mean_power_W",
    "lost_control",
)

#: The maneuver whose phases the table gives.
PHASE_MANEUVER = "takeoff-descent"

#: The time step (s) on which the reference is evaluated to find the phase boundaries.
PHASE_STEP_S = 1e-3

#: How far (m) the reference height must move from a level to have left it.
PHASE_TOLERANCE_M = 1e-12


def reference_phases(t_s: np.ndarray, z_ref_m: np.ndarray, tol_m: float = PHASE_TOLERANCE_M) -> dict[str, float]:
    """The climb and the descent of a reference height ``z_ref_m`` sampled at times ``t_s``
    (increasing): the climb runs from leaving the start height (the last sample at it before
    the reference first rises more than ``tol_m`` above it) to first reaching the top (the
    largest height, within ``tol_m``); the descent from leaving the top (its last sample
    there) to the last arrival at the final height (the first sample after which the
    reference stays within ``tol_m`` of it). The flown path plays no part."""
    t, z = np.asarray(t_s, dtype=float), np.asarray(z_ref_m, dtype=float)
    if t.ndim != 1 or t.shape != z.shape or t.size < 3:
        raise ValueError(f"t_s and z_ref_m must be 1-D of the same length, at least 3; got {t.shape} and {z.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(z)) and np.all(np.diff(t) > 0)):
        raise ValueError("t_s must be finite and increasing, and z_ref_m finite")
    if not (tol_m > 0 and math.isfinite(tol_m)):
        raise ValueError(f"tol_m = {tol_m} must be in (0, inf)")
    risen = np.flatnonzero(z > z[0] + tol_m)
    if risen.size == 0:
        raise ValueError(f"the reference never rises above its start height {z[0]} m (tol_m = {tol_m})")
    top = z.max()
    at_top = np.flatnonzero(z >= top - tol_m)
    final = z[-1]
    if final >= top - tol_m:
        raise ValueError(f"the reference does not descend after its top ({top} m); it ends at {final} m")
    away = np.flatnonzero(np.abs(z - final) > tol_m)
    return {
        "climb_start_s": float(t[risen[0] - 1]),
        "climb_end_s": float(t[at_top[0]]),
        "descent_start_s": float(t[at_top[-1]]),
        "descent_end_s": float(t[away[-1] + 1]),
    }


def phase_energy(t_s: np.ndarray, energy_J: np.ndarray, start_s: float, end_s: float) -> tuple[float, float] | None:
    """The energy (J) spent between ``start_s`` and ``end_s`` and its mean power (W), from a
    cumulative energy sampled at ``t_s`` and interpolated linearly at the two times; None
    where the samples do not reach ``end_s`` (a flight that lost control before)."""
    t, e = np.asarray(t_s, dtype=float), np.asarray(energy_J, dtype=float)
    if not end_s > start_s:
        raise ValueError(f"end_s = {end_s} must be after start_s = {start_s}")
    if start_s < t[0] or end_s > t[-1]:
        return None
    spent = float(np.interp(end_s, t, e) - np.interp(start_s, t, e))
    return spent, spent / (end_s - start_s)


def phase_row(flight: Flight, step_s: float = PHASE_STEP_S) -> dict[str, Any]:
    """The phases of a ``takeoff-descent`` flight: boundaries from its maneuver's reference
    evaluated every ``step_s`` (``_core.maneuver_reference``), energies from its history's
    cumulative ``energy_J`` with the flight's end appended."""
    if flight.maneuver != PHASE_MANEUVER:
        raise ValueError(f"maneuver = {flight.maneuver!r}: the phases are those of {PHASE_MANEUVER!r}")
    if not (0 < step_s <= 0.04):
        raise ValueError(f"step_s = {step_s} must be in (0, 0.04] s")
    h = flight.history
    duration = float(flight.summary["duration_s"])
    _, reference_duration = _core.maneuver_reference(flight.maneuver, np.zeros(1))
    t_ref = np.arange(0.0, reference_duration + 0.5 * step_s, step_s)
    reference, _ = _core.maneuver_reference(flight.maneuver, t_ref)
    bounds = reference_phases(t_ref, reference["z_m"])
    t, e = h["t_s"], h["energy_J"]
    if duration > t[-1]:
        t, e = np.append(t, duration), np.append(e, flight.summary["energy_J"])
    row: dict[str, Any] = {"controller": flight.controller, **bounds}
    for phase in ("climb", "descent"):
        spent = phase_energy(t, e, bounds[f"{phase}_start_s"], bounds[f"{phase}_end_s"])
        row[f"{phase}_energy_J"], row[f"{phase}_mean_power_W"] = spent if spent is not None else (None, None)
    row["maneuver_mean_power_W"] = float(flight.summary["mean_power_W"])
    row["lost_control"] = flight.lost_control
    return row


def phases_markdown(rows: list[dict[str, Any]]) -> str:
    """The phase table as Markdown."""
    lines = [
        "| controller | climb (s) | climb energy (J) | climb mean power (W) | descent (s) | descent energy (J) "
        "| descent mean power (W) | whole maneuver mean power (W) | lost control |",
        "|---|---|---:|---:|---|---:|---:|---:|---|",
    ]

    def cell(x: float | None, fmt: str) -> str:
        return "n/a (lost control)" if x is None else format(x, fmt)

    for r in rows:
        lines.append(
            f"| {r['controller'].upper()} | {r['climb_start_s']:.3f} to {r['climb_end_s']:.3f} "
            f"| {cell(r['climb_energy_J'], '.3f')} | {cell(r['climb_mean_power_W'], '.3f')} "
            f"| {r['descent_start_s']:.3f} to {r['descent_end_s']:.3f} | {cell(r['descent_energy_J'], '.3f')} "
            f"| {cell(r['descent_mean_power_W'], '.3f')} | {r['maneuver_mean_power_W']:.3f} "
            f"| {'yes' if r['lost_control'] else 'no'} |"
        )
    lines += [
        "",
        f"The phases come from the reference of `{PHASE_MANEUVER}` (evaluated every {PHASE_STEP_S * 1e3:g} ms), not "
        "from the flown path: the climb from its leaving the start height to first reaching its top, the descent "
        "from leaving the top to its last arrival at its final height. A phase's mean power is its energy E_IM "
        "(MODEL.md §4), the cumulative energy interpolated at the boundaries, over its duration.",
    ]
    return "\n".join(lines) + "\n"
