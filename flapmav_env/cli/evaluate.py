"""``flapmav evaluate``: saved PPO policies (single ones, groups of seeds or a whole study)
and the hand-tuned baselines (MIM, MIM+roll, SCFM) on every maneuver, over seeds (:mod:`flapmav_env.evaluation`): the rows
(``runs.csv``), the aggregates with their intervals (``evaluation.csv``), the tables of
:mod:`flapmav_env.aggregate` and the Pareto plot (``pareto.png``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..aggregate import aggregate
from ..evaluation import evaluate
from ..plots.pareto import plot_pareto


def cmd_evaluate(args: argparse.Namespace) -> None:
    out = Path(args.out)
    rows = evaluate(args.policy, args.seeds, out, progress=not args.quiet, video=args.video, side_by_side=args.side_by_side)
    plot_pareto(aggregate(rows), out / "pareto.png")
    print((out / "evaluation.md").read_text(), end="")
    print(f"wrote {out}/runs.csv, evaluation.csv, evaluation.md, pareto.md, actuation.md and pareto.png")
