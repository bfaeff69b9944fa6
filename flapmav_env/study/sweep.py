"""The force sweeps of one wing (body fixed, the right wing), as data: the MIM plane,
log10(k_rot) x psi0 at the nominal stroke, and the SCFM plane, the stroke frequency x the
split delta at k_rot = k_op and psi0 = 0 (thesis §5.4.1, Fig. 5.11); the power over both
(§5.4.2); and what a unit of force costs each method at hover.

- :func:`compute_grid`: the stroke averages on a :class:`SweepGrid` (the MIM plane);
- :func:`cross_sections`: the two cross-sections through hover (psi0 = 0 against k_rot,
  and k_rot = k_op against psi0), each computed on its own fine line through the trim;
- :func:`write_sweep_csv`: ``sweep.csv``, one row per grid point, forces in body weights
  (bw) and powers in W;
- :func:`compute_scfm_grid`, :func:`scfm_sections`, :func:`write_scfm_csv`: the same for
  the SCFM plane (:class:`ScfmGrid`), ``sweep_scfm.csv``;
- :func:`force_costs`: the power each method pays per newton of lift and of thrust at hover
  (``force_costs.csv`` and ``.md``).

The powers are MODEL.md §4's, per wing: the stroke power (mean |tau_phi * dphi/dt|) and
the impedance-actuator power (mean |P_IM|). With the commands held, as in every point of a
sweep, k_rot and psi0 do not change, so P_IM, which only their rates drive, is 0: the
column is computed, and it says that holding an impedance costs nothing in this model. An
impedance command costs power only while it changes (the flights' energy tables count it).

``flapmav sweep`` (:mod:`flapmav_env.cli.sweep`) writes them and draws the heatmaps and
the sections (:mod:`flapmav_env.plots.sweep`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core

# The three forces of the sweep: (key of the stroke averages, label).
FORCES = (("lift_N", "lift"), ("thrust_N", "thrust (forward +)"), ("lateral_N", "lateral (outward +)"))


@dataclass(frozen=True)
class SweepGrid:
    """The grid of a sweep: log10(k_rot / (N*m/rad)) and psi0 in degrees."""

    log10_krot_min: float = -3.5
    log10_krot_max: float = -1.0
    n_krot: int = 61
    psi0_max_deg: float = 40.0
    n_psi0: int = 41

    def __post_init__(self) -> None:
        if not self.log10_krot_min < self.log10_krot_max:
            raise ValueError(
                f"log10_krot_min = {self.log10_krot_min} must be below log10_krot_max = {self.log10_krot_max}"
            )
        for name in ("n_krot", "n_psi0"):
            n = getattr(self, name)
            if not 2 <= n <= 2001:
                raise ValueError(f"{name} = {n} is outside the allowed range [2, 2001]")
        if not 0 < self.psi0_max_deg < 90:
            raise ValueError(f"psi0_max_deg = {self.psi0_max_deg} is outside the allowed range (0, 90) deg")

    def log10_krot(self) -> np.ndarray:
        return np.linspace(self.log10_krot_min, self.log10_krot_max, self.n_krot)

    def psi0_deg(self) -> np.ndarray:
        return np.linspace(-self.psi0_max_deg, self.psi0_max_deg, self.n_psi0)


def _averages(
    params: _core.Params, krot: np.ndarray, psi0: np.ndarray, omega: float | None = None, split: float | None = None
) -> dict[str, np.ndarray]:
    return _core.stroke_average_batch(
        np.ascontiguousarray(krot, dtype=np.float64),
        np.ascontiguousarray(psi0, dtype=np.float64),
        omega=omega,
        split=split,
        params=params,
    )


def compute_grid(params: _core.Params, grid: SweepGrid, progress: bool = True) -> dict[str, np.ndarray]:
    """Stroke averages on the grid: arrays of shape (n_psi0, n_krot), one row per psi0."""
    from tqdm import tqdm

    krot = 10.0 ** grid.log10_krot()
    rows: dict[str, list[np.ndarray]] = {}
    for psi0_deg in tqdm(grid.psi0_deg(), desc="sweep", unit="row", disable=not progress):
        out = _averages(params, krot, np.full_like(krot, math.radians(psi0_deg)))
        for key, values in out.items():
            rows.setdefault(key, []).append(values)
    return {key: np.vstack(values) for key, values in rows.items()}


@dataclass(frozen=True)
class Sections:
    """The two cross-sections through hover: stroke averages (as from
    ``stroke_average_batch``) along psi0 = 0 against log10(k_rot), and along k_rot = k_op
    against psi0."""

    k_op: float
    log10_krot: np.ndarray
    along_krot: dict[str, np.ndarray]
    psi0_deg: np.ndarray
    along_psi0: dict[str, np.ndarray]


def cross_sections(params: _core.Params, grid: SweepGrid) -> Sections:
    """The cross-sections go exactly through hover, on lines of their own: 201 points in
    log10(k_rot) and 161 in psi0, over the span of ``grid``."""
    k_op = _core.trim(params).k_op
    fine_x = np.linspace(grid.log10_krot_min, grid.log10_krot_max, 201)
    along_k = _averages(params, 10.0**fine_x, np.zeros_like(fine_x))
    fine_psi0 = np.linspace(-grid.psi0_max_deg, grid.psi0_max_deg, 161)
    along_psi0 = _averages(params, np.full_like(fine_psi0, k_op), np.radians(fine_psi0))
    return Sections(k_op, fine_x, along_k, fine_psi0, along_psi0)


@dataclass(frozen=True)
class Plane:
    """A plane of stroke averages over two inputs, as the heatmaps draw it: ``data`` holds
    arrays of shape (len(y), len(x)); ``hover`` is where the vehicle hovers on it."""

    name: str
    x: np.ndarray
    x_label: str
    y: np.ndarray
    y_label: str
    hover: tuple[float, float]
    hover_label: str
    data: dict[str, np.ndarray]


@dataclass(frozen=True)
class Line:
    """A cross-section: stroke averages along ``x``, through hover at ``hover_x``."""

    x: np.ndarray
    x_label: str
    data: dict[str, np.ndarray]
    hover_x: float
    title: str


def mim_plane(grid: SweepGrid, data: dict[str, np.ndarray], k_op: float) -> Plane:
    """The MIM plane of :func:`compute_grid`."""
    return Plane(
        "MIM",
        grid.log10_krot(),
        "log10(k_rot / (N m/rad))",
        grid.psi0_deg(),
        "psi0 (deg)",
        (math.log10(k_op), 0.0),
        f"hover: k_op = {k_op:.3e}",
        data,
    )


def scfm_plane(grid: ScfmGrid, data: dict[str, np.ndarray], params: _core.Params) -> Plane:
    """The SCFM plane of :func:`compute_scfm_grid`."""
    f0 = params.stroke_omega / (2 * math.pi)
    return Plane(
        "SCFM",
        grid.frequency_hz(),
        "stroke frequency (Hz)",
        grid.split(),
        "split delta",
        (f0, params.stroke_split),
        f"hover: {f0:g} Hz, delta = {params.stroke_split:g}",
        data,
    )


def mim_lines(s: Sections) -> tuple[Line, Line]:
    """The MIM cross-sections as lines."""
    return (
        Line(s.log10_krot, "log10(k_rot / (N m/rad))", s.along_krot, math.log10(s.k_op), "MIM: psi0 = 0"),
        Line(s.psi0_deg, "psi0 (deg)", s.along_psi0, 0.0, f"MIM: k_rot = k_op = {s.k_op:.3e} N m/rad"),
    )


def scfm_lines(s: ScfmSections) -> tuple[Line, Line]:
    """The SCFM cross-sections as lines."""
    return (
        Line(
            s.frequency_hz,
            "stroke frequency (Hz)",
            s.along_frequency,
            s.frequency_hz0,
            f"SCFM: delta = {s.split0:g}, k_rot = k_op",
        ),
        Line(s.split, "split delta", s.along_split, s.split0, f"SCFM: {s.frequency_hz0:g} Hz, k_rot = k_op"),
    )


def write_sweep_csv(path: Path, grid: SweepGrid, data: dict[str, np.ndarray], weight: float) -> Path:
    """``sweep.csv``: one row per grid point of ``data`` (from :func:`compute_grid`), forces
    divided by ``weight`` (N; body weights in the file)."""
    x = grid.log10_krot()
    psi0_deg = grid.psi0_deg()
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["krot", "log10_krot", "psi0_deg", "lift_bw", "thrust_bw", "lateral_bw", *POWERS])
        for i, p0 in enumerate(psi0_deg):
            for j, xj in enumerate(x):
                w.writerow([f"{10.0**xj:.6e}", f"{xj:.6f}", f"{p0:.6f}", *_cells(data, i, j, weight)])
    return path


# The powers of the sweeps' CSVs, per wing (MODEL.md §4).
POWERS = ("stroke_power_W", "impedance_power_W")


def _cells(data: dict[str, np.ndarray], i: int, j: int, weight: float) -> list[str]:
    """One grid point's forces (in body weights) and powers; a non-finite one is refused (the
    core refuses a diverged average; this keeps a NaN out of the table whatever its source)."""
    values = [*(data[key][i, j] / weight for key, _ in FORCES), *(data[key][i, j] for key in POWERS)]
    names = [*(key for key, _ in FORCES), *POWERS]
    for name, v in zip(names, values):
        if not math.isfinite(v):
            raise ValueError(f"{name} = {v} at grid point ({i}, {j}) is not finite: no NaN goes into a sweep table")
    return [f"{v:.8f}" for v in values]


@dataclass(frozen=True)
class ScfmGrid:
    """The grid of the SCFM plane: the stroke frequency omega / (2 pi) in Hz (both wings
    share it) and the split-cycle fraction delta of the wing, at k_rot = k_op and psi0 = 0."""

    frequency_hz_min: float = 12.0
    frequency_hz_max: float = 32.0
    n_frequency: int = 41
    split_min: float = 0.3
    split_max: float = 0.7
    n_split: int = 41

    def __post_init__(self) -> None:
        if not 0 < self.frequency_hz_min < self.frequency_hz_max:
            raise ValueError(
                f"frequency_hz_min = {self.frequency_hz_min} must be in (0, frequency_hz_max = {self.frequency_hz_max}) Hz"
            )
        if not 0 < self.split_min < self.split_max < 1:
            raise ValueError(
                f"split_min = {self.split_min} and split_max = {self.split_max} must satisfy 0 < split_min < split_max < 1"
            )
        for name in ("n_frequency", "n_split"):
            n = getattr(self, name)
            if not 2 <= n <= 2001:
                raise ValueError(f"{name} = {n} is outside the allowed range [2, 2001]")

    def frequency_hz(self) -> np.ndarray:
        return np.linspace(self.frequency_hz_min, self.frequency_hz_max, self.n_frequency)

    def split(self) -> np.ndarray:
        return np.linspace(self.split_min, self.split_max, self.n_split)


def _scfm_point(params: _core.Params, k_op: float, frequency_hz: float, split: float) -> dict[str, np.ndarray]:
    return _averages(params, np.array([k_op]), np.array([0.0]), omega=2 * math.pi * frequency_hz, split=split)


def _stack(points: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {key: np.concatenate([p[key] for p in points]) for key in points[0]}


def compute_scfm_grid(params: _core.Params, grid: ScfmGrid, progress: bool = True) -> dict[str, np.ndarray]:
    """Stroke averages on the SCFM plane: arrays of shape (n_split, n_frequency), one row per split."""
    from tqdm import tqdm

    k_op = _core.trim(params).k_op
    rows: dict[str, list[np.ndarray]] = {}
    for split in tqdm(grid.split(), desc="SCFM sweep", unit="row", disable=not progress):
        row = _stack([_scfm_point(params, k_op, f, float(split)) for f in grid.frequency_hz()])
        for key, values in row.items():
            rows.setdefault(key, []).append(values)
    return {key: np.vstack(values) for key, values in rows.items()}


@dataclass(frozen=True)
class ScfmSections:
    """The SCFM plane's two cross-sections through hover: stroke averages along delta = the
    nominal split against the frequency, and along the nominal frequency against delta."""

    frequency_hz0: float
    split0: float
    frequency_hz: np.ndarray
    along_frequency: dict[str, np.ndarray]
    split: np.ndarray
    along_split: dict[str, np.ndarray]


def scfm_sections(params: _core.Params, grid: ScfmGrid) -> ScfmSections:
    """Through hover (the nominal stroke at k_op), on lines of their own: 201 points in
    frequency and 161 in split, over the span of ``grid``."""
    k_op = _core.trim(params).k_op
    f0, split0 = params.stroke_omega / (2 * math.pi), params.stroke_split
    frequency = np.linspace(grid.frequency_hz_min, grid.frequency_hz_max, 201)
    split = np.linspace(grid.split_min, grid.split_max, 161)
    along_f = _stack([_scfm_point(params, k_op, float(f), split0) for f in frequency])
    along_split = _stack([_scfm_point(params, k_op, f0, float(d)) for d in split])
    return ScfmSections(f0, split0, frequency, along_f, split, along_split)


def write_scfm_csv(path: Path, grid: ScfmGrid, data: dict[str, np.ndarray], weight: float) -> Path:
    """``sweep_scfm.csv``: one row per point of the SCFM plane (from
    :func:`compute_scfm_grid`), forces in body weights, powers in W."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frequency_hz", "omega", "split", "lift_bw", "thrust_bw", "lateral_bw", *POWERS])
        for i, split in enumerate(grid.split()):
            for j, f in enumerate(grid.frequency_hz()):
                w.writerow([f"{f:.6f}", f"{2 * math.pi * f:.6f}", f"{split:.6f}", *_cells(data, i, j, weight)])
    return path


#: The inputs each method uses for each force at hover (thesis §5.4): the name of the
#: input, its unit, and how far from hover the search for a force step may go.
_INPUTS = {
    ("MIM", "lift"): ("log10(k_rot / k_op)", "1"),
    ("MIM", "thrust"): ("psi0", "rad"),
    ("SCFM", "lift"): ("omega", "rad/s"),
    ("SCFM", "thrust"): ("split", "1"),
}
#: The columns of force_costs.csv.
COST_COLUMNS = (
    "method",
    "force",
    "input",
    "input_unit",
    "force_slope_N",
    "power_slope_W",
    "marginal_cost_W_per_N",
    "step_bw",
    "input_step",
    "power_step_W",
    "step_cost_W_per_N",
)


def force_costs(params: _core.Params, step_bw: float = 0.05, h: float = 1e-3) -> list[dict[str, Any]]:
    """What a newton of force costs each method at hover, per wing (the mechanism behind
    the energy tables). For each method and force, with the input that produces it (MIM:
    log10(k_rot / k_op) for lift and psi0 for thrust; SCFM: omega for lift and the split
    for thrust; the other inputs at hover):

    - the **marginal cost**: the slope of the stroke power over the slope of the force in
      that input, by central differences of relative step ``h`` (of the input's scale: 1
      for log10 k_rot and split, 1 rad for psi0, omega itself for omega). Where the power
      is symmetric about hover (thrust, in both methods) it is close to 0: the first newton
      is nearly free;
    - the **step cost**: the power increase that ``step_bw`` body weights more of the
      force (more lift; forward thrust) take, over that force step (W per N), the input
      found by bisection.

    Powers are the stroke power (MODEL.md §4); the impedance power of a held command is 0.
    """
    if not 0 < step_bw < 0.5:
        raise ValueError(f"step_bw = {step_bw} is outside the allowed range (0, 0.5) bw")
    if not 0 < h < 0.1:
        raise ValueError(f"h = {h} is outside the allowed range (0, 0.1)")
    trim = _core.trim(params)
    k_op, omega0, split0 = trim.k_op, params.stroke_omega, params.stroke_split
    force_key = {"lift": "lift_N", "thrust": "thrust_N"}

    def at(method: str, force: str, x: float) -> tuple[float, float]:
        if method == "MIM":
            krot, psi0 = (k_op * 10.0**x, 0.0) if force == "lift" else (k_op, x)
            a = _core.stroke_average(krot, psi0, params=params)
        else:
            omega, split = (x, split0) if force == "lift" else (omega0, x)
            a = _core.stroke_average(k_op, 0.0, omega=omega, split=split, params=params)
        return float(getattr(a, force_key[force])), float(a.stroke_power_W)

    # Hover, the scale of each input for the difference step, and where the search for
    # the force step may end (the direction that gives more lift or forward thrust).
    hover = {("MIM", "lift"): 0.0, ("MIM", "thrust"): 0.0, ("SCFM", "lift"): omega0, ("SCFM", "thrust"): split0}
    scale = {("MIM", "lift"): 1.0, ("MIM", "thrust"): 1.0, ("SCFM", "lift"): omega0, ("SCFM", "thrust"): 1.0}
    end = {
        ("MIM", "lift"): math.log10(trim.k_peak / k_op),  # lift grows toward the peak, on the soft side of k_op
        ("MIM", "thrust"): -params.psi0_max,  # psi0 < 0 thrusts forward
        ("SCFM", "lift"): 2.0 * omega0,
        ("SCFM", "thrust"): split0 - 0.25,  # a shorter downstroke thrusts forward
    }
    rows: list[dict[str, Any]] = []
    weight = params.weight_N
    for (method, force), (name, unit) in _INPUTS.items():
        key = (method, force)
        x0, dx = hover[key], h * scale[key]
        (f_hi, p_hi), (f_lo, p_lo) = at(method, force, x0 + dx), at(method, force, x0 - dx)
        f0, p0 = at(method, force, x0)
        force_slope, power_slope = (f_hi - f_lo) / (2 * dx), (p_hi - p_lo) / (2 * dx)
        target = step_bw * weight
        a, b = x0, end[key]
        if at(method, force, b)[0] - f0 < target:
            raise ValueError(f"{method} cannot add {step_bw} bw of {force} between {name} = {x0:g} and {b:g}")
        for _ in range(60):  # bisection on F(x) - F0 - target, monotonic between hover and the end
            mid = 0.5 * (a + b)
            if at(method, force, mid)[0] - f0 < target:
                a = mid
            else:
                b = mid
        x = 0.5 * (a + b)
        f, p = at(method, force, x)
        rows.append(
            {
                "method": method,
                "force": force,
                "input": name,
                "input_unit": unit,
                "force_slope_N": force_slope,
                "power_slope_W": power_slope,
                "marginal_cost_W_per_N": power_slope / force_slope,
                "step_bw": step_bw,
                "input_step": x - x0,
                "power_step_W": p - p0,
                "step_cost_W_per_N": (p - p0) / (f - f0),
            }
        )
    return rows


def force_costs_markdown(rows: list[dict[str, Any]], hover_power_W: float) -> str:
    """The table of the model's results page: what a unit of force costs each method at hover."""

    def cost(v: float) -> str:
        return f"{round(v, 3) + 0.0:.3f}"  # no "-0.000"

    lines = [
        f"| method | force | input | marginal cost (W/N) | input step for +{rows[0]['step_bw']:g} bw | power step (W, per wing) | step cost (W/N) |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        unit = "" if r["input_unit"] == "1" else f" {r['input_unit']}"
        lines.append(
            f"| {r['method']} | {r['force']} | {r['input']} | {cost(r['marginal_cost_W_per_N'])} | "
            f"{r['input_step']:+.4g}{unit} | {r['power_step_W']:+.4f} | {cost(r['step_cost_W_per_N'])} |"
        )
    lines += [
        "",
        f"Hover: k_rot = k_op, psi0 = 0 and the nominal stroke; the stroke power of one wing there is {hover_power_W:.4f} W.",
        "",
    ]
    return "\n".join(lines)
