"""The ``flapmav`` command line (also ``python -m flapmav_env``).

Subcommands, one module each beside this one (this module builds the parser and runs them):

- ``flapmav forces``: stroke averages of one wing (the right one), body fixed (:mod:`.model`).
- ``flapmav trim``: the hover stiffness k_op (:mod:`.model`).
- ``flapmav sweep``: lift, thrust, lateral force and power over MIM's plane (log10(k_rot) x psi0) and SCFM's (frequency x split), and the cost of a unit of force, as CSV and plots (:mod:`.sweep`).
- ``flapmav fly``: one maneuver with a baseline controller (MIM or SCFM): summary, CSV, plot (:mod:`.flights`).
- ``flapmav replay``: a flight or a policy's episode (or two side by side) in 3-D, one offline HTML page (:mod:`.replay`).
- ``flapmav bench``: every maneuver with both controllers: energy tables and plots (:mod:`.flights`).
- ``flapmav bench-throughput``: stroke cycles per second, with accuracy (:mod:`.throughput`).
- ``flapmav bench-scale``: RLlib's sampling with 0, 1, 2 env runners against SB3 (:mod:`.throughput`).
- ``flapmav bench-core``: the Rust core at a git revision against this tree's (:mod:`.throughput`).
- ``flapmav train``: train a policy from a training config, with time-to-MIM (:mod:`.train`).
- ``flapmav bench-training``: end-to-end training timed to MIM's level (:mod:`.training`).
- ``flapmav evaluate``: saved PPO policies and the baselines, over seeds (:mod:`.evaluate`).
- ``flapmav thesis``: the thesis's figures beside the model's (:mod:`.thesis`).
- ``flapmav sysid``: system identification of the wing around hover (:mod:`.sysid`).
- ``flapmav coupling``: the decoupling study around hover (:mod:`.coupling`).
- ``flapmav drift``: the sideways drift while yawing toward a target, with and without the stroke bias's roll coupling (:mod:`.drift`).
- ``flapmav robustness``: the learned policies against the hand-tuned controllers under model error (:mod:`.robustness`).
- ``flapmav serve``: the dm_env_rpc environment server (:mod:`.serve`).
- ``flapmav bench-server``: the server under load, against stepping in process (:mod:`.serve`).
- ``flapmav soak``: many vehicles for minutes: memory, throughput, non-finite values, replays (:mod:`.soak`).

Flags take degrees and hertz where their names say so; everything else is SI. Bad input
ends the command with exit status 2 and one line on stderr. The commands are the only
modules that draw pictures (:mod:`flapmav_env.plots`, :mod:`flapmav_env.replay`).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .. import _core
from ..benchmark.core_pair import CASE_S, ROUNDS
from ..benchmark.throughput import BATCHES, BUDGET_S, REPEATS
from ..study.evaluation import EVAL_SEEDS, MANEUVER_TASKS
from ..study.flight import CONTROLLERS, MANEUVERS
from ..study.sweep import ScfmGrid, SweepGrid
from .common import CliError, add_policy_argument
from .coupling import add_parser as add_coupling_parser
from .drift import add_parser as add_drift_parser
from .evaluate import cmd_evaluate
from .flights import cmd_bench, cmd_fly
from .model import cmd_forces, cmd_trim
from .replay import add_parser as add_replay_parser
from .robustness import add_parser as add_robustness_parser
from .serve import add_parsers as add_serve_parsers
from .soak import add_parser as add_soak_parser
from .sweep import cmd_sweep
from .sysid import add_parser as add_sysid_parser
from .thesis import cmd_thesis
from .throughput import cmd_bench_core, cmd_bench_scale, cmd_bench_throughput
from .train import add_parser as add_train_parser
from .training import add_parser as add_bench_training_parser

__all__ = ["CliError", "build_parser", "main"]

# Which flag sets which core parameter, so that an error about a parameter can name the
# flag the user typed.
_FLAG_OF = {
    "krot": "--krot",
    "psi0": "--psi0-deg",
    "bias": "--bias-deg",
    "amplitude": "--amplitude-deg",
    "omega": "--frequency-hz",
    "split": "--split",
    "duration_s": "--duration",
    "distance_m": "--distances",
    "bearing_deg": "--bearings",
}


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and ``-h`` still shows usage)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> object:
        # Python 3.11's argparse drops a lone "--" given as an option's value (--duration=--)
        # and hands the command an empty list in place of a number.
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one argument, got '--'")
        return super()._get_values(action, arg_strings)


def _video_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() not in (".mp4", ".gif"):
        raise argparse.ArgumentTypeError(f"--video = {text!r}: the file must end in .mp4 or .gif")
    return path


def _finite(text: str) -> float:
    """A float flag that refuses NaN and infinities up front."""
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flapmav", description=__doc__.split("\n\n")[0])
    parser.add_argument("--version", action="version", version=f"flapmav {_core.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(
        name: str, func: Callable[[argparse.Namespace], None], help_: str, config: bool = True
    ) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(func=func)
        if config:
            p.add_argument("--config", type=Path, metavar="FILE", help="TOML or JSON file of parameter overrides")
        return p

    nominal = _core.Params()
    f = add("forces", cmd_forces, "Stroke-averaged forces and power of one wing (the right one), body fixed.")
    f.add_argument("--krot", type=_finite, metavar="N*m/rad", help="joint stiffness k_rot (default: k_op)")
    f.add_argument("--psi0-deg", type=_finite, metavar="D", help="spring equilibrium psi0 (default 0)")
    f.add_argument("--bias-deg", type=_finite, metavar="D", help="stroke bias beta_phi (default: config)")
    f.add_argument(
        "--amplitude-deg",
        type=_finite,
        metavar="D",
        help=f"stroke amplitude A0 (default: config, {math.degrees(nominal.stroke_amplitude):g})",
    )
    f.add_argument(
        "--frequency-hz",
        type=_finite,
        metavar="F",
        help=f"flapping frequency (default: config, {nominal.stroke_omega / (2 * math.pi):g})",
    )
    f.add_argument(
        "--split",
        type=_finite,
        metavar="S",
        help=f"split-cycle fraction delta in (0, 1) (default {nominal.stroke_split:g})",
    )
    f.add_argument("--json", action="store_true", help="print one JSON object")

    t = add("trim", cmd_trim, "The hover stiffness k_op: two wings lift one body weight, stiff side of the peak.")
    t.add_argument("--json", action="store_true", help="print one JSON object")

    s = add(
        "sweep",
        cmd_sweep,
        "Lift, thrust, lateral force and power over MIM's plane (log10(k_rot) x psi0) and SCFM's (frequency x split), and what a unit of force costs each: CSV, tables and PNG plots.",
    )
    s.add_argument("--out", required=True, metavar="DIR", help="output folder")
    grid = SweepGrid()
    s.add_argument(
        "--log10-krot-min",
        type=_finite,
        default=grid.log10_krot_min,
        metavar="X",
        help=f"default {grid.log10_krot_min:g}",
    )
    s.add_argument(
        "--log10-krot-max",
        type=_finite,
        default=grid.log10_krot_max,
        metavar="X",
        help=f"default {grid.log10_krot_max:g}",
    )
    s.add_argument(
        "--n-krot", type=int, default=grid.n_krot, metavar="N", help=f"grid points in k_rot (default {grid.n_krot})"
    )
    s.add_argument(
        "--psi0-max-deg",
        type=_finite,
        default=grid.psi0_max_deg,
        metavar="D",
        help=f"psi0 spans +-D (default {grid.psi0_max_deg:g})",
    )
    s.add_argument(
        "--n-psi0", type=int, default=grid.n_psi0, metavar="N", help=f"grid points in psi0 (default {grid.n_psi0})"
    )
    scfm = ScfmGrid()
    s.add_argument(
        "--frequency-hz-min",
        type=_finite,
        default=scfm.frequency_hz_min,
        metavar="F",
        help=f"SCFM plane: lowest stroke frequency (default {scfm.frequency_hz_min:g})",
    )
    s.add_argument(
        "--frequency-hz-max",
        type=_finite,
        default=scfm.frequency_hz_max,
        metavar="F",
        help=f"SCFM plane: highest stroke frequency (default {scfm.frequency_hz_max:g})",
    )
    s.add_argument(
        "--n-frequency",
        type=int,
        default=scfm.n_frequency,
        metavar="N",
        help=f"SCFM plane: grid points in frequency (default {scfm.n_frequency})",
    )
    s.add_argument(
        "--split-min",
        type=_finite,
        default=scfm.split_min,
        metavar="S",
        help=f"SCFM plane: smallest split delta (default {scfm.split_min:g})",
    )
    s.add_argument(
        "--split-max",
        type=_finite,
        default=scfm.split_max,
        metavar="S",
        help=f"SCFM plane: largest split delta (default {scfm.split_max:g})",
    )
    s.add_argument(
        "--n-split",
        type=int,
        default=scfm.n_split,
        metavar="N",
        help=f"SCFM plane: grid points in split (default {scfm.n_split})",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")

    fl = add("fly", cmd_fly, "Fly one maneuver with a baseline controller.")
    fl.add_argument("--controller", required=True, choices=CONTROLLERS)
    fl.add_argument(
        "--maneuver",
        required=True,
        metavar="NAME",
        help=f"one of {', '.join(MANEUVERS)}, or a waypoint .toml/.csv file",
    )
    fl.add_argument("--duration", type=_finite, metavar="S", help="flight time (default: the maneuver's)")
    fl.add_argument(
        "--gains",
        type=Path,
        metavar="FILE",
        help="flight config (gains, limits) TOML, over the shipped one: only what it sets changes",
    )
    fl.add_argument("--csv", type=Path, metavar="FILE", help="write the time history")
    fl.add_argument("--plot", type=Path, metavar="FILE.png", help="write the thesis's panels")
    fl.add_argument(
        "--video",
        type=_video_path,
        metavar="FILE.mp4",
        help="write a video of the flight, a frame per stroke cycle (.mp4 or .gif; needs moviepy)",
    )
    fl.add_argument("--json", action="store_true", help="print one JSON object")

    add_replay_parser(add, _finite)

    b = add("bench", cmd_bench, "Fly every maneuver with both controllers: energy tables and plots.")
    b.add_argument("--out", default="results/bench", metavar="DIR", help="output folder (default results/bench)")
    b.add_argument(
        "--gains",
        type=Path,
        metavar="FILE",
        help="flight config (gains, limits) TOML, over the shipped one: only what it sets changes",
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")

    th = add(
        "thesis",
        cmd_thesis,
        "The thesis's figures beside the model's: thesis_comparison.csv and .md, psi20_readings.csv and .md, psi20_cycle.png.",
    )
    th.add_argument(
        "--figures",
        type=Path,
        metavar="FILE",
        help="a figures file (default: the shipped one, flapmav_env/study/thesis_figures.md)",
    )
    th.add_argument("--out", default="results/thesis", metavar="DIR", help="output folder (default results/thesis)")

    tp = add(
        "bench-throughput",
        cmd_bench_throughput,
        "Stroke cycles per second of the Rust core, the Python vector env and NumPy, with accuracy.",
        config=False,
    )
    tp.add_argument(
        "--out", default="results/throughput", metavar="DIR", help="output folder (default results/throughput)"
    )
    tp.add_argument(
        "--budget",
        type=_finite,
        default=BUDGET_S,
        metavar="S",
        help=f"seconds per case, all rounds together (default {BUDGET_S:g}; about a minute in all)",
    )
    tp.add_argument(
        "--repeats",
        type=int,
        default=REPEATS,
        metavar="N",
        help=f"rounds, each measuring every case once; a case's best round counts (default {REPEATS})",
    )
    tp.add_argument(
        "--max-batch", type=int, default=max(BATCHES), metavar="N", help=f"largest batch (default {max(BATCHES)})"
    )
    tp.add_argument(
        "--ppo-config",
        metavar="FILE",
        help="also profile SB3 PPO on this training config (needs the train extra): steps/s and the environment's share",
    )
    tp.add_argument(
        "--ppo-envs",
        type=int,
        nargs="+",
        default=[64, 256],
        metavar="N",
        help="environment counts profiled besides the config's own (default 64 256)",
    )
    tp.add_argument(
        "--ppo-rounds",
        type=int,
        default=3,
        metavar="N",
        help="rounds of PPO at the four thread settings (torch and the environment, each at its default or 1 thread), "
        "a fresh process each (default 3)",
    )
    tp.add_argument("--quiet", action="store_true", help="no progress bar")

    bc = add(
        "bench-core",
        cmd_bench_core,
        "The Rust core at a git revision against this tree's, under this tree's Python: the environments' "
        "throughput (and SB3 PPO at every default), the two builds taking turns.",
        config=False,
    )
    bc.add_argument("--base", required=True, metavar="REV", help="the git revision to build the base's core from")
    bc.add_argument(
        "--out", default="results/throughput", metavar="DIR", help="output folder (default results/throughput)"
    )
    bc.add_argument(
        "--ppo-config",
        metavar="FILE",
        help="also time SB3 PPO at every library default on this training config (needs the train extra)",
    )
    bc.add_argument(
        "--rounds",
        type=int,
        default=ROUNDS,
        metavar="N",
        help=f"rounds, each measuring every case on both sides; a side's best round counts (default {ROUNDS})",
    )
    bc.add_argument(
        "--seconds",
        type=_finite,
        default=CASE_S,
        metavar="S",
        help=f"seconds per case, side and round (default {CASE_S:g})",
    )
    bc.add_argument("--quiet", action="store_true", help="no progress bar")

    sc = add(
        "bench-scale",
        cmd_bench_scale,
        "Environment steps per second of RLlib (0, 1, 2 env runners) and SB3 on one training config (needs the train and scale extras).",
        config=False,
    )
    sc.add_argument(
        "--ppo-config", required=True, type=Path, metavar="FILE", help="a training config (training/configs/*.toml)"
    )
    sc.add_argument("--out", default="results/scale", metavar="DIR", help="output folder (default results/scale)")
    sc.add_argument(
        "--env-runners",
        type=int,
        nargs="+",
        default=[0, 1, 2],
        metavar="N",
        help="RLlib's remote env runners, one case each (default 0 1 2)",
    )
    sc.add_argument(
        "--iterations",
        type=int,
        default=3,
        metavar="N",
        help="timed iterations per case, after one warm-up (default 3)",
    )

    add_train_parser(add)
    add_bench_training_parser(add)
    ev = add(
        "evaluate",
        cmd_evaluate,
        "Score saved PPO policies (needs the train extra) and the hand-tuned baselines on every maneuver, over seeds.",
        config=False,
    )
    add_policy_argument(
        ev,
        "a folder written by training/train_ppo.py, a group of seed<S>/ folders or a study of groups (repeatable). "
        "Load only policies you trust: SB3 models are read without unpickling, but RLlib checkpoints are pickles by Ray's design",
    )
    ev.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=list(EVAL_SEEDS),
        metavar="S",
        help=f"episode seeds (default {' '.join(map(str, EVAL_SEEDS))}, apart from the training runs')",
    )
    ev.add_argument(
        "--out", default="results/evaluation", metavar="DIR", help="output folder (default results/evaluation)"
    )
    ev.add_argument(
        "--video",
        type=Path,
        metavar="DIR",
        help="also record each run's first episode (.mp4) and each policy beside MIM (.gif); needs moviepy",
    )
    ev.add_argument(
        "--side-by-side",
        default="Square",
        metavar="TASK",
        help="the maneuver of the policy-beside-MIM animations (default Square)",
    )
    ev.add_argument(
        "--tasks", nargs="+", metavar="TASK", help=f"only these maneuvers (default: all, {' '.join(MANEUVER_TASKS)})"
    )
    ev.add_argument("--quiet", action="store_true", help="no progress bar")

    add_sysid_parser(add, _finite)
    add_coupling_parser(add, _finite)
    add_drift_parser(add, _finite)
    add_robustness_parser(add)
    add_serve_parsers(add, _finite)
    add_soak_parser(add, _finite)
    return parser


def _explain(message: str) -> str:
    """Prefix a core error about a parameter with the flag that set it."""
    name = message.split(" = ", 1)[0]
    flag = _FLAG_OF.get(name)
    return f"{flag}: {message}" if flag else message


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.func(args)
    except (ValueError, CliError, OSError) as e:
        message = " ".join(str(e).split())  # one line, whatever the source
        print(f"flapmav {args.command}: error: {_explain(message)}", file=sys.stderr)
        return 2
    return 0
