"""``flapmav soak``: the soak (:mod:`flapmav_env.benchmark.soak`): ``soak.csv``,
``soak_timeline.csv``, ``soak.md`` and ``soak.png``. It exits with status 1 if any value was
not finite or a replay differed (the figures are written all the same)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from .common import CliError


def cmd_soak(args: argparse.Namespace) -> None:
    from ..benchmark.soak import COLUMNS, PHASES, TIMELINE_COLUMNS, available, markdown, rows, run_soak, timeline
    from ..plots.soak import plot_soak
    from ..study.tables import write_csv

    phases = tuple(args.phases.split(",")) if args.phases else PHASES
    unknown = [p for p in phases if p not in PHASES]
    if unknown:
        raise CliError(f"--phases = {args.phases}: {', '.join(unknown)} is not among {', '.join(PHASES)}")
    if not args.phases:  # by default, every phase this installation can run
        for p in phases:
            if (why := available(p)) is not None:
                print(f"skipping the {p} phase: {why}", file=sys.stderr)
        phases = tuple(p for p in phases if available(p) is None)
    elif missing := [(p, why) for p in phases if (why := available(p)) is not None]:
        raise CliError(f"--phases {missing[0][0]}: {missing[0][1]}")
    try:
        results = run_soak(
            args.seconds,
            args.vehicles,
            args.task,
            args.seed,
            phases,
            args.interval_s,
            progress=None if args.quiet else print,
        )
    except ValueError as e:
        raise CliError(
            str(e)
            .replace("seconds = ", "--seconds = ")
            .replace("vehicles = ", "--vehicles = ")
            .replace("interval_s = ", "--interval-s = ")
        ) from None
    out = Path(args.out)
    write_csv(out / "soak.csv", rows(results), COLUMNS)
    write_csv(out / "soak_timeline.csv", timeline(results), TIMELINE_COLUMNS)
    (out / "soak.md").write_text(markdown(results, args.seconds))
    plot_soak(timeline(results), out / "soak.png")
    print((out / "soak.md").read_text(), end="")
    print(f"wrote {out}/soak.csv, soak_timeline.csv, soak.md and soak.png")
    if any(r.nonfinite or not r.replay_identical for r in results):
        raise SystemExit(1)


def add_parser(add: Callable[..., argparse.ArgumentParser], finite: Callable[[str], float]) -> None:
    """The ``soak`` subcommand (``add`` is the parser's own helper)."""
    s = add(
        "soak",
        cmd_soak,
        "The soak: many vehicles for minutes with random actions and resets, in the vector env, the SB3 adapter and through the server: memory, throughput, non-finite values, replays.",
        config=False,
    )
    s.add_argument("--out", required=True, metavar="DIR", help="output folder")
    s.add_argument(
        "--seconds", type=finite, default=600.0, metavar="S", help="the whole soak's time budget (default 600)"
    )
    s.add_argument("--vehicles", type=int, default=1024, metavar="N", help="vehicles in each phase (default 1024)")
    s.add_argument("--task", default="Hover", help="the task (default Hover)")
    s.add_argument("--seed", type=int, default=0, help="seeds the actions, resets and the replayed vehicle (default 0)")
    s.add_argument(
        "--phases",
        metavar="LIST",
        help="comma-separated, of vector, sb3, server (default: all this installation can run)",
    )
    s.add_argument(
        "--interval-s", type=finite, default=5.0, metavar="S", help="the timeline's sampling interval (default 5)"
    )
    s.add_argument("--quiet", action="store_true", help="no progress lines")
