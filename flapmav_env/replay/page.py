"""The page of a replay: the data it gets (:func:`page_data`), and the HTML file with three.js
and the data inlined (:func:`render_page`)."""

from __future__ import annotations

import json
import math
import re
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..envs.render import DRAWN_CHORD_PER_SPAN
from .runs import Run

#: Where Debian's ``libjs-three`` (three.js r111) puts the library and its orbit controls.
THREE_DIR = Path("/usr/share/javascript/three")
THREE_FILES = ("three.min.js", "examples/js/controls/OrbitControls.js")
#: The wing's pose is sampled this many times over each row's stroke cycle.
SAMPLES_PER_CYCLE = 16
#: The largest file written (bytes): a 25 s flight stays under it with every row.
MAX_BYTES = 5_000_000
#: The drawn body: its length and diameter (m), a drawing proportion only.
BODY_LENGTH_M = 0.03
BODY_DIAMETER_M = 0.012

_TEMPLATE = Path(__file__).with_name("page.html")


def three_js(folder: Path = THREE_DIR) -> str:
    """three.js and its OrbitControls, read from Debian's ``libjs-three``."""
    missing = [name for name in THREE_FILES if not (folder / name).is_file()]
    if missing:
        raise FileNotFoundError(
            f"three.js is missing ({folder / missing[0]}): install Debian's package libjs-three "
            "(apt-get install libjs-three; make build-all does it as root)"
        )
    return "\n".join((folder / name).read_text() for name in THREE_FILES)


def stroke_angle(tau: np.ndarray, bias: float, amplitude: float, split: float) -> np.ndarray:
    """The stroke angle phi at ``tau``, the fraction of the cycle gone (MODEL.md §2.1: the
    split cycle, a plain cosine at split 0.5; the first part is the backstroke)."""
    tau = np.asarray(tau, dtype=float)
    first = tau < split
    phase = np.where(first, math.pi * tau / split, math.pi + math.pi * (tau - split) / (1 - split))
    return bias + amplitude * np.cos(phase)


def stroke_direction(tau: np.ndarray, split: float) -> np.ndarray:
    """The stroke velocity's direction and size, -1 to 1 (sin of the half-cycle's phase, its sign s of §2.2)."""
    tau = np.asarray(tau, dtype=float)
    return np.where(tau < split, -np.sin(math.pi * tau / split), np.sin(math.pi * (tau - split) / (1 - split)))


def wing_samples(run: Run, rows: np.ndarray, samples: int = SAMPLES_PER_CYCLE) -> np.ndarray:
    """Each chosen row's wing poses over its cycle: (rows x samples x 4) of phi and psi of the
    right wing, then of the left (rad).

    phi is the stroke of MODEL.md §2.1 at the row's bias, omega and split. psi is drawn from
    the core's stroke average for the row's k_rot, psi0, bias, omega and split
    (``_core.stroke_average``: its smallest and largest pitch over the periodic cycle): it
    swings between the two against the stroke velocity (§2.4: the air pushes the trailing
    edge back), a drawing of the pitch rather than its integration within the cycle."""
    p = run.params
    tau = np.arange(samples) / samples
    out = np.zeros((len(rows), samples, 4))
    for j, k in enumerate(rows):
        for side in (0, 1):
            split = float(run.split[k, side])
            bias, omega = float(run.bias[k]), float(run.omega[k])
            avg = _core.stroke_average(
                float(run.krot[k, side]), float(run.psi0[k, side]), bias=bias, omega=omega, split=split, params=p
            )
            mid, half = (avg.pitch_max + avg.pitch_min) / 2, (avg.pitch_max - avg.pitch_min) / 2
            v = stroke_direction(tau, split)
            out[j, :, 2 * side] = stroke_angle(tau, bias, p.stroke_amplitude, split)
            out[j, :, 2 * side + 1] = mid - half * np.tanh(4 * v) / math.tanh(4)
    return out


def _r(a: Any, digits: int) -> list[Any]:
    return np.round(np.asarray(a, dtype=float), digits).tolist()


def run_data(run: Run, every: int = 1) -> dict[str, Any]:
    """What the page gets of one run: every ``every``-th row (and the last), rounded to 0.1 mm,
    1e-4 rad and 4 significant digits of k_rot."""
    n = len(run.t_s)
    rows = np.unique(np.r_[np.arange(0, n, every), n - 1])
    p = run.params
    return {
        "label": run.label,
        "actuation": run.actuation,
        "end_s": round(run.end_s, 6),
        "t": _r(run.t_s[rows], 6),
        "position": _r(run.position_m[rows], 4),
        "reference": _r(run.reference_m[rows], 4),
        "attitude": _r(run.attitude[rows], 5),
        "speed": _r(run.speed_mps[rows], 4),
        "error": _r(run.error_m[rows], 4),
        "energy": _r(run.energy_J[rows], 5),
        "krot": [[float(f"{v:.4g}") for v in pair] for pair in run.krot[rows]],
        "psi0": _r(run.psi0[rows], 4),
        "bias": _r(run.bias[rows], 4),
        "omega": _r(run.omega[rows], 3),
        "split": _r(run.split[rows], 4),
        "wings": _r(wing_samples(run, rows), 4),
        "vehicle": {
            "span_m": p.wing_span,
            "chord_m": DRAWN_CHORD_PER_SPAN * p.wing_span,
            "root_m": [p.u0, 0.0, p.h0],
            "amplitude": p.stroke_amplitude,
            "body_length_m": BODY_LENGTH_M,
            "body_diameter_m": BODY_DIAMETER_M,
        },
    }


def page_data(runs: list[Run], every: int = 1) -> dict[str, Any]:
    """The data of the whole page: each run's (:func:`run_data`), the clock's end, and how
    many wing samples a cycle has."""
    if not runs:
        raise ValueError("runs is empty: a replay needs at least one run")
    if every < 1:
        raise ValueError(f"every = {every} is outside the allowed range: at least 1")
    return {
        "samples_per_cycle": SAMPLES_PER_CYCLE,
        "every": every,
        "end_s": max(r.end_s for r in runs),
        "runs": [run_data(r, every) for r in runs],
    }


def render_page(data: dict[str, Any], three: str, title: str = "flapmav replay") -> str:
    """The page: the template with three.js and the data inlined (no network at view time)."""
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    values = {"__TITLE__": escape(title), "/*__THREE__*/": three, "__DATA__": payload}
    return re.sub(r"__TITLE__|/\*__THREE__\*/|__DATA__", lambda m: values[m.group()], _TEMPLATE.read_text())
