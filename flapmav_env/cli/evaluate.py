"""``flapmav evaluate``: saved PPO policies and both baselines on every maneuver, over seeds
(:mod:`flapmav_env.evaluation`): ``evaluation.csv`` and ``evaluation.md``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..evaluation import evaluate


def cmd_evaluate(args: argparse.Namespace) -> None:
    out = Path(args.out)
    evaluate(args.policy, args.seeds, out, progress=not args.quiet, video=args.video)
    print((out / "evaluation.md").read_text(), end="")
    print(f"wrote {out}/evaluation.csv and .md")
