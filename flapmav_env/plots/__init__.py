"""Pictures: every matplotlib figure of flapmav, written to PNG files.

One module per subject: :mod:`.flight` (a flight's panels), :mod:`.bench` (energy per
maneuver), :mod:`.sweep` (the force sweeps), :mod:`.sysid` (the identified wing's Bode
plots), :mod:`.coupling` (the decoupling study's surfaces), :mod:`.throughput` (the throughput
benchmark), :mod:`.soak` (the soak's throughput and memory over time), :mod:`.learning` (learning curves), :mod:`.training` (time-to-MIM) and :mod:`.pareto` (energy against tracking
error of learned and hand-tuned agents). They draw data computed elsewhere
(:mod:`flapmav_env.study.flight`, :mod:`flapmav_env.study.sweep`, :mod:`flapmav_env.benchmark`,
:mod:`flapmav_env.study.aggregate`); only
the commands (:mod:`flapmav_env.cli`, training/plot_learning.py) call them.
"""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
