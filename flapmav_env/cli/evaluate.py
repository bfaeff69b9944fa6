"""``flapmav evaluate``: saved PPO policies (single ones, groups of seeds or a whole study)
and the hand-tuned baselines (MIM, MIM+roll, SCFM) on every maneuver, over seeds (:mod:`flapmav_env.study.evaluation`): the rows
(``runs.csv``), the aggregates with their intervals (``evaluation.csv``), the tables of
:mod:`flapmav_env.study.aggregate` and the Pareto plot (``pareto.png``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..plots.pareto import plot_pareto
from ..study.aggregate import aggregate
from ..study.evaluation import MANEUVER_TASKS, evaluate
from .common import CliError


def cmd_evaluate(args: argparse.Namespace) -> None:
    out = Path(args.out)
    tasks = tuple(args.tasks or MANEUVER_TASKS)
    unknown = [t for t in tasks if t not in MANEUVER_TASKS]
    if unknown:
        raise CliError(f"--tasks = {' '.join(unknown)} is not among the maneuvers {', '.join(MANEUVER_TASKS)}")
    side = args.side_by_side if args.side_by_side in tasks or args.video is not None else tasks[0]
    rows = evaluate(
        args.policy, args.seeds, out, tasks=tasks, progress=not args.quiet, video=args.video, side_by_side=side
    )
    plot_pareto(aggregate(rows), out / "pareto.png")
    print((out / "evaluation.md").read_text(), end="")
    print(f"wrote {out}/runs.csv, evaluation.csv, evaluation.md, pareto.md, actuation.md, pareto.png and versions.json")
