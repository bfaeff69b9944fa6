"""``flapmav bench-throughput``: the measurement (:mod:`flapmav_env.benchmark.throughput`,
which writes ``throughput.csv`` and ``throughput.md``), then ``throughput.png``
(:mod:`flapmav_env.plots.throughput`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..benchmark.throughput import BATCHES, default_substeps, run
from ..plots.throughput import plot_throughput
from .common import CliError


def cmd_bench_throughput(args: argparse.Namespace) -> None:
    out = Path(args.out)
    batches = tuple(b for b in BATCHES if b <= args.max_batch)
    if not batches:
        raise CliError(f"--max-batch = {args.max_batch} is below the smallest batch, 1")
    if args.repeats < 1:
        raise CliError(f"--repeats = {args.repeats} is outside the allowed range [1, inf)")
    if args.budget <= 0:
        raise CliError(f"--budget = {args.budget} is outside the allowed range (0, inf) s")
    rows = run(out, batches=batches, budget=args.budget, repeats=args.repeats, progress=not args.quiet)
    plot_throughput(rows, default_substeps(), out / "throughput.png")
    print((out / "throughput.md").read_text(), end="")
    print(f"wrote {out}/throughput.csv, .md and .png")
