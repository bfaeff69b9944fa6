"""``flapmav bench-training``: end-to-end training, timed to MIM's level
(:mod:`flapmav_env.benchmark.training`): ``training.csv``, ``curves.csv``, ``training.md``
and ``training.png`` (:mod:`flapmav_env.plots.training`), and each run's folder under
``runs/``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from .common import CliError

#: The issue's target: Hover's time-to-MIM with the fast recipe (s, mean over its seeds).
TARGET_S = 60.0


def cmd_bench_training(args: argparse.Namespace) -> None:
    from ..benchmark import training
    from ..learn.learners import LEARNERS
    from ..plots.training import plot_training
    from ..study.tables import write_csv, write_versions
    from .train import ALGOS

    try:
        cases = training.cases_of(Path(args.cases))
    except (OSError, ValueError) as e:
        raise CliError(f"--cases = {str(args.cases)!r}: {e}") from None
    if args.only:
        unknown = [label for label in args.only if label not in {c.label for c in cases}]
        if unknown:
            raise CliError(f"--only = {' '.join(unknown)}: not among the cases {', '.join(c.label for c in cases)}")
        cases = [c for c in cases if c.label in args.only]
    for case in cases:
        if case.algo not in ALGOS:
            raise CliError(f"case {case.label!r}: algo = {case.algo!r}; flapmav bench-training runs {', '.join(ALGOS)}")
        try:
            LEARNERS[case.algo].load()
        except ImportError as e:
            raise CliError(f"case {case.label!r}: {e}") from None
    out = Path(args.out)
    rows, curves = training.run(cases, out / "runs", progress=None if args.quiet else print)
    write_csv(out / "training.csv", rows, training.COLUMNS)
    write_csv(out / "curves.csv", curves, training.CURVE_COLUMNS)
    from ..learn.train import hardware, versions

    used = versions(next((LEARNERS[c.algo] for c in cases if LEARNERS[c.algo].module == "sbx"), None))
    machine = f"{hardware()}; " + ", ".join(f"{k} {v}" for k, v in used.items())
    (out / "training.md").write_text(training.markdown(rows, machine, TARGET_S))
    plot_training(curves, rows, out / "training.png")
    write_versions(out)
    print((out / "training.md").read_text(), end="")
    print(f"wrote {out}/training.csv, curves.csv, training.md, training.png and versions.json")


def add_parser(add: Callable[..., argparse.ArgumentParser]) -> None:
    p = add(
        "bench-training",
        cmd_bench_training,
        "Time end-to-end training to MIM's level (time-to-MIM), each learner and seed a process of its own (needs the train extra, and jax for SBX).",
        config=False,
    )
    p.add_argument(
        "--cases", type=Path, required=True, metavar="FILE", help="the cases (training/benchmarks/training.toml)"
    )
    p.add_argument("--only", nargs="+", metavar="LABEL", help="only the cases of these labels")
    p.add_argument("--out", default="results/training", metavar="DIR", help="output folder (default results/training)")
    p.add_argument("--quiet", action="store_true", help="no line per run")
