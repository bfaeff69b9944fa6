"""The decoupling study of the impedance-controlled wing around hover (thesis §5.3.2,
Fig. 5.10), as data (``flapmav coupling``).

Over a grid of frequencies f_K and f_Ψ, three runs of the wing at hover (body fixed,
through the impedance filter, ``_core.cycle_response``):

- δK alone, ``delta_k_amplitude`` · sin(2π f_K t): its lift is the *ideal* lift F_Zi, its
  thrust the *disturbance* thrust F_Xd;
- ψ0 alone, ``psi0_amplitude`` · sin(2π f_Ψ t): the disturbance lift F_Zd and the ideal
  thrust F_Xi;
- both at once: the *overall* forces F_Zo and F_Xo.

At each grid point, the Pearson correlation of the overall force with the ideal one and
with the disturbance, for lift and thrust: four surfaces over (f_K, f_Ψ). The thesis's
reading is that below 10 Hz the overall force correlates strongly with the ideal one and
weakly with the disturbance. Here a point is **decoupled** when, for both forces, the
correlation with the ideal force is at least ``ideal_min`` (0.9) and that with the
disturbance at most ``disturbance_max`` (0.3) in magnitude; the **bandwidth** is the
highest f such that every grid point with f_K, f_Ψ <= f is decoupled. These two thresholds
are this study's choice (the thesis gives its surfaces, not numbers), and options.

**Averaging** (an option, as the thesis does not say which it took):

- ``cycle``: each stroke cycle's average, once a cycle (25 Hz at the nominal stroke). A
  command above 12.5 Hz aliases into it;
- ``moving``: a sliding one-cycle average at every substep. It does not alias; it
  attenuates a command at f by the one-cycle window's sinc, with zeros at multiples of the
  stroke frequency.

The grid starts at ``f_min_hz`` (1 Hz by default), not 0: a sine at 0 Hz is a constant
command, whose forces have no variance to correlate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _core

if TYPE_CHECKING:
    from typing import Self

#: The four surfaces: (column, force, which run it is correlated with).
SURFACES = (
    ("r_lift_ideal", "lift_N", "ideal"),
    ("r_lift_disturbance", "lift_N", "disturbance"),
    ("r_thrust_ideal", "thrust_N", "ideal"),
    ("r_thrust_disturbance", "thrust_N", "disturbance"),
)
COLUMNS = ("averaging", "f_k_hz", "f_psi_hz", *(s[0] for s in SURFACES))
AVERAGINGS = ("cycle", "moving")


class CouplingSetup(_core.CouplingSetup):
    """The study (see the module docs): the core's ``CouplingSetup`` (``flapmav_core::study``),
    whose field table holds every setting's unit, meaning, default and allowed range
    (``CouplingSetup.fields()``), with the grid added.

    ``CouplingSetup(**settings)`` starts from the defaults and refuses an unknown name, a
    wrong type, a value out of its range or a combination that the core's rules refuse
    (``f_min_hz`` not below ``f_max_hz``; too much work, n² · ``duration_s``) by name; the
    settings are read as attributes, and ``to_dict()``, ``replace()``, ``==`` and
    ``repr()`` come with the core's class. A setup is immutable."""

    __slots__ = ()

    def replace(self, **changes: Any) -> Self:
        """A copy with some settings changed."""
        return type(self)(**{**self.to_dict(), **changes})

    def frequencies_hz(self) -> np.ndarray:
        return np.linspace(self.f_min_hz, self.f_max_hz, self.n)


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's correlation coefficient of two series; 0 where either is constant."""
    a, b = np.asarray(a, dtype=float) - np.mean(a), np.asarray(b, dtype=float) - np.mean(b)
    norm = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b) / norm if norm > 0 else 0.0


def _run(
    params: _core.Params, k_op: float, cycles: int, moving: bool, dk: float, f_k: float, psi0: float, f_psi: float
) -> dict[str, np.ndarray]:
    def sine(amplitude: float, f: float) -> np.ndarray | None:
        return np.array([[amplitude, f, 0.0]]) if amplitude != 0 else None

    return _core.cycle_response(
        k_op,
        0.0,
        cycles=cycles,
        filter=True,
        moving=moving,
        delta_k=sine(dk, f_k),
        psi0_sines=sine(psi0, f_psi),
        params=params,
    )


def study(
    setup: CouplingSetup, params: _core.Params, averagings: Sequence[str] = AVERAGINGS, progress: bool = True
) -> list[dict[str, Any]]:
    """The rows of coupling.csv: the four correlations at every grid point, per averaging."""
    from tqdm import tqdm

    for a in averagings:
        if a not in AVERAGINGS:
            raise ValueError(f"averaging = {a!r} is not one of {', '.join(AVERAGINGS)}")
    k_op = _core.trim(params).k_op
    cycles = max(2, math.ceil(setup.duration_s * params.stroke_omega / (2 * math.pi)))
    freqs = setup.frequencies_hz()
    rows = []
    for averaging in averagings:
        moving = averaging == "moving"
        alone_k = {f: _run(params, k_op, cycles, moving, setup.delta_k_amplitude, f, 0.0, 0.0) for f in freqs}
        alone_psi = {f: _run(params, k_op, cycles, moving, 0.0, 0.0, setup.psi0_amplitude, f) for f in freqs}
        for f_k in tqdm(freqs, desc=f"coupling ({averaging})", unit="row", disable=not progress):
            for f_psi in freqs:
                both = _run(params, k_op, cycles, moving, setup.delta_k_amplitude, f_k, setup.psi0_amplitude, f_psi)
                ideal = {"lift_N": alone_k[f_k]["lift_N"], "thrust_N": alone_psi[f_psi]["thrust_N"]}
                disturbance = {"lift_N": alone_psi[f_psi]["lift_N"], "thrust_N": alone_k[f_k]["thrust_N"]}
                row: dict[str, Any] = {"averaging": averaging, "f_k_hz": float(f_k), "f_psi_hz": float(f_psi)}
                for column, force, which in SURFACES:
                    row[column] = correlation((ideal if which == "ideal" else disturbance)[force], both[force])
                rows.append(row)
    return rows


def decoupled(row: dict[str, Any], setup: CouplingSetup) -> bool:
    """Whether a grid point meets the criterion of the module docs, for both forces."""
    return all(
        row[f"r_{force}_ideal"] >= setup.ideal_min and abs(row[f"r_{force}_disturbance"]) <= setup.disturbance_max
        for force in ("lift", "thrust")
    )


def bandwidth_hz(rows: Sequence[dict[str, Any]], setup: CouplingSetup) -> float | None:
    """The highest grid frequency f such that every point with f_K, f_Ψ <= f is
    decoupled; None if not even the lowest point is."""
    best = None
    for f in setup.frequencies_hz():
        inside = [r for r in rows if r["f_k_hz"] <= f + 1e-9 and r["f_psi_hz"] <= f + 1e-9]
        if not inside or not all(decoupled(r, setup) for r in inside):
            break
        best = float(f)
    return best


def markdown(rows: Sequence[dict[str, Any]], setup: CouplingSetup) -> str:
    """The summary on the model's results page: the bandwidth per averaging, and the worst correlations below it."""
    lines = [
        "| averaging | decoupled below (Hz) | lowest r(ideal, overall) there, lift / thrust | largest abs r(disturbance, overall) there, lift / thrust |",
        "|---|---:|---:|---:|",
    ]
    for averaging in sorted({r["averaging"] for r in rows}, key=AVERAGINGS.index):
        mine = [r for r in rows if r["averaging"] == averaging]
        bw = bandwidth_hz(mine, setup)
        inside = [r for r in mine if bw is not None and r["f_k_hz"] <= bw + 1e-9 and r["f_psi_hz"] <= bw + 1e-9]
        if inside:
            ideal = " / ".join(f"{min(r[f'r_{x}_ideal'] for r in inside):.3f}" for x in ("lift", "thrust"))
            dist = " / ".join(f"{max(abs(r[f'r_{x}_disturbance']) for r in inside):.3f}" for x in ("lift", "thrust"))
        else:
            ideal = dist = "—"
        lines.append(f"| {averaging} | {'none' if bw is None else f'{bw:g}'} | {ideal} | {dist} |")
    lines += [
        "",
        f"Decoupled: r(ideal, overall) >= {setup.ideal_min:g} and |r(disturbance, overall)| <= {setup.disturbance_max:g} for lift and thrust; "
        f"grid {setup.f_min_hz:g} to {setup.f_max_hz:g} Hz in {setup.n} steps each; δK amplitude {setup.delta_k_amplitude:g}, "
        f"ψ0 amplitude {setup.psi0_amplitude:g} rad; {setup.duration_s:g} s a run, through the 10 Hz filter.",
        "",
    ]
    return "\n".join(lines)
