"""Replays: a flight or an episode in 3-D, as one self-contained HTML page (three.js r111
from Debian's ``libjs-three`` and the runs' data inlined, so that it opens offline).

``write(path, runs)`` writes the page of ``runs``: each a :class:`Run`, a baseline's
:class:`~flapmav_env.study.flight.Flight` (``fly``'s result) or an episode of a policy
(:func:`episode`). Several runs share one scene and one clock. ``flapmav replay`` is the
command (:mod:`flapmav_env.cli.replay`).

The page shows, per run:

- the body (a drawn ellipsoid, its nose along body x) and its stroke arc, the amplitude about
  the filtered bias beta_phi;
- both wings at their stroke angle phi and pitch psi, ``SAMPLES_PER_CYCLE`` poses a stroke
  cycle (phi is the stroke of MODEL.md §2.1; psi is drawn between the pitch extremes the
  core's stroke average gives for the cycle's impedance and stroke, see :func:`wing_samples`);
- the reference path, its current point, and the trail flown so far;
- a ground grid (0.1 m lines, metre marks).

Between rows the position is interpolated linearly and the attitude spherically; the wings
take the row's cycle at the phase of the time within it. Controls: play and pause, speed
from 1/50x to 1x real time, a time slider, orbit, pan and zoom (three.js's OrbitControls),
follow mode and a reset of the view. A heads-up display gives, per run, the time, the
position error, the speed, k_rot and psi0 per wing (or omega and delta under SCFM), beta_phi
and the energy so far, beside a plot of energy and error against time with the time's
cursor. The page sets ``window.replayReady`` once it has drawn, and ``window.replay`` holds
its scene (objects named ``body-<i>``, ``wing-r-<i>``, ``wing-l-<i>``, ``reference-<i>``,
``trail-<i>``, ``grid``) and ``setTime(t)``.

A page is at most ``MAX_BYTES`` (5 MB): a 25 s flight with every row is far below it;
``every`` keeps every N-th row of a longer one, and a page over the limit is an error that
says which ``every`` would do.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from ..study.flight import Flight
from .page import MAX_BYTES, SAMPLES_PER_CYCLE, page_data, render_page, three_js, wing_samples
from .runs import Run, episode, quaternion_xyz

__all__ = [
    "MAX_BYTES",
    "SAMPLES_PER_CYCLE",
    "Run",
    "episode",
    "page_data",
    "quaternion_xyz",
    "three_js",
    "wing_samples",
    "write",
]


def _as_run(run: Run | Flight) -> Run:
    if isinstance(run, Run):
        return run
    if isinstance(run, Flight):
        return Run.of_flight(run)
    raise TypeError(f"a run is a Run or a Flight, not {type(run).__name__}")


def write(
    path: str | Path,
    runs: Sequence[Run | Flight] | Run | Flight,
    *,
    every: int = 1,
    max_bytes: int = MAX_BYTES,
    title: str | None = None,
) -> Path:
    """Writes the replay of ``runs`` (one, or several sharing the clock) to ``path`` and
    returns it. Keeps every ``every``-th row; raises ``ValueError`` if the page would be
    larger than ``max_bytes``, naming the ``every`` that fits."""
    items = [runs] if isinstance(runs, (Run, Flight)) else list(runs)
    chosen = [_as_run(r) for r in items]
    three = three_js()
    name = title or " vs ".join(r.label for r in chosen)

    def page(n: int) -> str:
        return render_page(page_data(chosen, n), three, name)

    text = page(every)
    size = len(text.encode())
    if size > max_bytes:
        rows = max(len(r.t_s) for r in chosen)
        base = len(page(rows).encode())  # the first and last rows only
        if base > max_bytes:
            raise ValueError(f"max_bytes = {max_bytes} is below the page's own {base} bytes: no replay fits")
        need = max(every + 1, math.ceil(every * (size - base) / max(max_bytes - base, 1)))
        while need < rows and len(page(need).encode()) > max_bytes:
            need += max(1, need // 10)
        raise ValueError(
            f"the replay would be {size / 1e6:.2f} MB, over the {max_bytes / 1e6:g} MB limit: "
            f"keep fewer rows with --every {need}"
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
