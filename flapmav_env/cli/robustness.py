"""``flapmav robustness``: the learned policies against the hand-tuned controllers under model
error (:mod:`flapmav_env.study.robustness`).

Scores the baselines and every policy of ``--policy`` (a policy, a group of seeds or a study)
on the maneuvers at the nominal point, at each point of the grid of single-parameter errors
(body mass, spring stiffness gain, wing pitch damping, observation and actuation delay,
position noise) and under joint random draws of the model, and writes into the output folder
``robustness.csv`` (one row per maneuver, agent and point), ``robustness_savings.csv`` (MIM's
saving over SCFM per maneuver and point), ``robustness_summary.csv`` (over the maneuvers),
``robustness.md``, ``robustness.png`` and ``versions.json``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from ..envs import checks
from ..plots.robustness import plot_robustness
from ..study.evaluation import MANEUVER_TASKS
from ..study.robustness import (
    COLUMNS,
    ERRORS,
    FIRST_SEED,
    SAVING_COLUMNS,
    SUMMARY_COLUMNS,
    episode_seeds,
    errors_named,
    markdown,
    study,
)
from ..study.tables import write_csv, write_versions
from .common import CliError, add_policy_argument

#: The defaults: with them the baselines and four groups of five policies (the study's
#: mim_w2, regimes_mim_w8, residual_mim_roll_w2_f0.1 and residual_scfm_w8) on every maneuver
#: took 11 min 6 s on two cores (AMD EPYC; a single score() of 10 episodes, 0.03 to 0.4 s).
EPISODES = 10
JOINT_EPISODES = 100


def cmd_robustness(args: argparse.Namespace) -> None:
    tasks = tuple(args.tasks or MANEUVER_TASKS)
    unknown = [t for t in tasks if t not in MANEUVER_TASKS]
    if unknown:
        raise CliError(f"--tasks = {' '.join(unknown)} is not among the maneuvers {', '.join(MANEUVER_TASKS)}")
    if args.seeds is not None:
        if len(set(args.seeds)) != len(args.seeds):
            raise CliError(f"--seeds = {' '.join(map(str, args.seeds))} repeats a seed")
        seeds = [checks.seed(s, "--seeds") for s in args.seeds]
    else:
        if args.episodes < 1:
            raise CliError(f"--episodes = {args.episodes} is below 1")
        seeds = episode_seeds(args.episodes)
    if args.joint_episodes < 0:
        raise CliError(f"--joint-episodes = {args.joint_episodes} is below 0")
    joint_seeds = episode_seeds(args.joint_episodes) if args.joint_episodes else []
    try:
        errors = errors_named(args.errors) if args.errors is not None else ERRORS
    except ValueError as e:
        raise CliError(f"--errors: {e}") from None
    for p in args.policy:
        if not Path(p).is_dir():
            raise CliError(f"--policy = {p}: no such folder")
    result = study(args.policy, tasks, seeds, joint_seeds, errors=errors, progress=not args.quiet)
    out = Path(args.out)
    files = [
        write_csv(out / "robustness.csv", result.rows, COLUMNS),
        write_csv(out / "robustness_savings.csv", result.savings, SAVING_COLUMNS),
        write_csv(out / "robustness_summary.csv", result.summary, SUMMARY_COLUMNS),
    ]
    (out / "robustness.md").write_text(markdown(result))
    files += [
        out / "robustness.md",
        plot_robustness(result.summary, out / "robustness.png", errors),
        write_versions(out),
    ]
    if not args.quiet:
        print((out / "robustness.md").read_text(), end="")
    for f in files:
        print(f)


def add_parser(add: Callable[..., argparse.ArgumentParser]) -> None:
    """The ``robustness`` subcommand (``add`` is the parser's own helper)."""
    r = add(
        "robustness",
        cmd_robustness,
        "The learned policies against the hand-tuned controllers under model error: each error of the grid "
        "(mass, spring gain, pitch damping, delays, position noise) alone, and joint random draws of the model.",
        config=False,
    )
    add_policy_argument(
        r,
        "a policy folder, a group of seed<S>/ folders or a study of groups (repeatable; needs the train extra). "
        "Load only policies you trust (see flapmav evaluate)",
    )
    r.add_argument(
        "--tasks", nargs="+", metavar="TASK", help=f"only these maneuvers (default: all, {' '.join(MANEUVER_TASKS)})"
    )
    n = r.add_mutually_exclusive_group()
    n.add_argument("--seeds", type=int, nargs="+", metavar="S", help="the episode seeds of every run")
    n.add_argument(
        "--episodes",
        type=int,
        default=EPISODES,
        metavar="N",
        help=f"episodes per run, seeds {FIRST_SEED} to {FIRST_SEED}+N-1 (default {EPISODES}; with the default "
        f"{JOINT_EPISODES} joint episodes, the baselines and four groups of five policies on every maneuver took "
        "11 minutes on two cores, measured)",
    )
    r.add_argument(
        "--joint-episodes",
        type=int,
        default=JOINT_EPISODES,
        metavar="N",
        help=f"episodes per run under the joint draws, each its own vehicle (default {JOINT_EPISODES}; 0: none)",
    )
    r.add_argument(
        "--errors",
        nargs="+",
        metavar="NAME",
        help=f"only these errors of the grid (default: all, {' '.join(e.name for e in ERRORS)})",
    )
    r.add_argument("--out", required=True, metavar="DIR", help="output folder")
    r.add_argument("--quiet", action="store_true", help="no progress bar and no table on stdout")
