"""``flapmav replay``: a flight or a policy's episode in 3-D, one self-contained HTML page
(:mod:`flapmav_env.replay`), to open offline in a browser.

A run is a baseline's flight (``--controller C``, repeatable, on ``--maneuver``: a name or a
waypoint file, flown by :func:`flapmav_env.study.flight.fly`; ``mim+roll`` is MIM with its
roll loop) or a saved policy's episode (``--policy DIR``, repeatable, on ``--task`` from
``--seed``, read by :func:`flapmav_env.study.evaluation.learned_agent`). Several runs share one
scene and one clock, for example::

    flapmav replay --controller mim --maneuver forward --out forward.html
    flapmav replay --policy training/policies/study/mim_w2/seed0 --controller mim --maneuver square --out square.html

``--screenshot FILE.png`` also takes a picture of the page in headless Chromium
(:mod:`flapmav_env.replay.browser`). A task names its maneuver and a maneuver its task (``Square`` and ``square``), so one of the
two is enough.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import _core
from ..replay import MAX_BYTES, Run, episode, write
from ..study.evaluation import EVAL_SEEDS, learned_agent, policy_folders
from ..study.flight import CONTROLLERS, MANEUVERS, fly, with_roll_loop
from .common import CliError, add_policy_argument, load_params

#: The baselines a replay flies: the core's controllers, and MIM with its roll loop.
REPLAY_CONTROLLERS = (*CONTROLLERS, "mim+roll")
_TASK_OF = {t["maneuver"]: t["name"] for t in _core.TASK_TABLE if t["maneuver"]}
_MANEUVER_OF = {task: maneuver for maneuver, task in _TASK_OF.items()}


def add_parser(add: Callable[..., argparse.ArgumentParser], finite: Callable[[str], float]) -> None:
    r = add(
        "replay",
        cmd_replay,
        "A flight or a policy's episode in 3-D: one self-contained HTML page (three.js from Debian's libjs-three) to open offline.",
    )
    r.add_argument(
        "--controller",
        action="append",
        default=[],
        choices=REPLAY_CONTROLLERS,
        help="a baseline's flight on --maneuver (repeatable)",
    )
    r.add_argument("--maneuver", metavar="NAME", help=f"one of {', '.join(MANEUVERS)}, or a waypoint .toml/.csv file")
    r.add_argument("--duration", type=finite, metavar="S", help="the baselines' flight time (default: the maneuver's)")
    r.add_argument(
        "--gains",
        type=Path,
        metavar="FILE",
        help="the baselines' flight config (gains, limits) TOML, over the shipped one",
    )
    add_policy_argument(
        r,
        "a saved policy's episode on --task (repeatable; a group of seed<S>/ folders gives its first). "
        "Load only policies you trust",
    )
    r.add_argument(
        "--task", metavar="TASK", help=f"the policies' task (default: --maneuver's), one of {', '.join(_core.TASKS)}"
    )
    r.add_argument(
        "--seed", type=int, default=EVAL_SEEDS[0], metavar="S", help=f"the episode's seed (default {EVAL_SEEDS[0]})"
    )
    r.add_argument(
        "--every",
        type=int,
        default=1,
        metavar="N",
        help=f"keep every N-th row (cycle or step), to stay under the {MAX_BYTES / 1e6:g} MB limit (default 1)",
    )
    r.add_argument(
        "--max-mb",
        type=finite,
        default=MAX_BYTES / 1e6,
        metavar="MB",
        help=f"the largest page written (default {MAX_BYTES / 1e6:g}); a larger one is an error that names the --every to use",
    )
    r.add_argument("--out", required=True, type=Path, metavar="FILE.html", help="the page to write")
    r.add_argument(
        "--screenshot",
        type=Path,
        metavar="FILE.png",
        help="also a PNG of the page in headless Chromium (Debian's chromium and Playwright, the test extra)",
    )
    r.add_argument("--at", type=finite, metavar="S", help="the screenshot's time (default: the middle of the clock)")
    r.add_argument("--follow", action="store_true", help="the screenshot follows the first run, close up")


def _runs(args: argparse.Namespace) -> list[Run]:
    if not args.controller and not args.policy:
        raise CliError("nothing to replay: give --controller (with --maneuver) or --policy (with --task)")
    if not args.max_mb > 0:
        raise CliError(f"--max-mb = {args.max_mb:g} is outside the allowed range: above 0")
    if args.every < 1:
        raise CliError(f"--every = {args.every} is outside the allowed range: at least 1")
    maneuver = args.maneuver
    task = args.task
    if task is not None and task not in _core.TASKS:
        raise CliError(f"--task = {task!r} is not one of {', '.join(_core.TASKS)}")
    if maneuver is None and task is not None:
        maneuver = _MANEUVER_OF.get(task)
    if task is None and maneuver is not None:
        task = _TASK_OF.get(str(maneuver))
    runs = []
    params = load_params(args.config)
    for controller in args.controller:
        if maneuver is None:
            raise CliError("--controller needs --maneuver (or a --task that flies a maneuver)")
        if maneuver not in MANEUVERS and not Path(maneuver).suffix:
            raise CliError(
                f"--maneuver = {maneuver!r} is not one of {', '.join(MANEUVERS)}, nor a waypoint .toml/.csv file"
            )
        base = controller.split("+")[0]
        gains: Any = with_roll_loop(args.gains) if controller == "mim+roll" else args.gains
        flight = fly(base, maneuver, duration_s=args.duration, params=params, gains=gains)
        runs.append(Run.of_flight(flight, label=controller.upper(), params=params))
    for folder in args.policy:
        if task is None:
            raise CliError("--policy needs --task (or a --maneuver that is a task's)")
        if not folder.is_dir():
            raise CliError(f"--policy = {folder}: no such folder")
        try:
            found = policy_folders(folder)
        except (ValueError, FileNotFoundError) as e:
            raise CliError(f"--policy = {folder}: no policy there ({e})") from e
        if not (found[0] / "model.zip").is_file() and not (found[0] / "checkpoint").is_dir():
            raise CliError(f"--policy = {found[0]}: no policy there (its train_meta.json has no model.zip beside it)")
        agent = learned_agent(found[0])
        runs.append(episode(agent, task, args.seed, label=f"{agent.name} (seed {agent.training_seed})"))
    return runs


def cmd_replay(args: argparse.Namespace) -> None:
    runs = _runs(args)
    try:
        path = write(args.out, runs, every=args.every, max_bytes=int(args.max_mb * 1e6))
    except FileNotFoundError as e:  # three.js is missing: name the package
        raise CliError(str(e)) from e
    size = path.stat().st_size
    print(
        f"wrote {path} ({size / 1e6:.2f} MB): {' vs '.join(r.label for r in runs)}, {max(r.end_s for r in runs):.2f} s"
    )
    if args.screenshot:
        from ..replay import browser

        reason = browser.missing()
        if reason:
            raise CliError(f"--screenshot: {reason}")
        try:
            shot = browser.screenshot(path, args.screenshot, args.at, follow=args.follow)
        except RuntimeError as e:
            raise CliError(f"--screenshot: {e}") from e
        print(f"wrote {shot}")
