"""``flapmav sysid``: the system identification of the wing around hover
(:mod:`flapmav_env.study.sysid`), with the impedance filter in the loop and bypassed.

Writes into the output folder:

- ``sysid.csv``: per filter setting, channel and excited line: frequency (Hz), magnitude
  (dB of bw per unit input), phase (deg), coherence, and the complex gain;
- ``sysid_models.csv`` and ``.md``: each channel's fitted (K + K_r s) / (τ s + 1), its fit
  error, and the static slope at hover beside its K;
- ``sysid_bode.png``: the Bode plots in the thesis's layout.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from ..plots.sysid import plot_bode
from ..study.sysid import COLUMNS, MODEL_COLUMNS, SysidSetup, identify, models_markdown
from ..study.tables import write_csv, write_versions
from .common import load_params


def cmd_sysid(args: argparse.Namespace) -> None:
    setup = SysidSetup(
        delta_k_amplitude=args.delta_k_amplitude,
        psi0_amplitude=args.psi0_amplitude,
        f_min_hz=args.f_min_hz,
        f_max_hz=args.f_max_hz,
        period_cycles=args.period_cycles,
        periods=args.periods,
        lines=args.lines,
        seed=args.seed,
    )
    filters = {"both": (True, False), "on": (True,), "bypassed": (False,)}[args.filter]
    lines, models = identify(setup, load_params(args.config), filters)
    out = Path(args.out)
    files = [
        write_csv(out / "sysid.csv", lines, COLUMNS),
        write_csv(out / "sysid_models.csv", models, MODEL_COLUMNS),
        plot_bode(lines, models, out / "sysid_bode.png"),
    ]
    (out / "sysid_models.md").write_text(models_markdown(models, setup))
    files.append(write_versions(out))
    print((out / "sysid_models.md").read_text(), end="")
    for f in [*files, out / "sysid_models.md"]:
        print(f)


def add_parser(add: Callable[..., argparse.ArgumentParser], finite: Callable[[str], float]) -> None:
    """The ``sysid`` subcommand (``add`` is the parser's own helper)."""
    setup = SysidSetup()
    s = add(
        "sysid",
        cmd_sysid,
        "System identification of the wing around hover (thesis §5.3.1): ETFE, fitted models and Bode plots.",
        config=True,
    )
    s.add_argument("--out", required=True, metavar="DIR", help="output folder")
    s.add_argument(
        "--filter",
        choices=("both", "on", "bypassed"),
        default="both",
        help="the impedance filter in the loop, bypassed, or both (default both)",
    )
    s.add_argument(
        "--delta-k-amplitude",
        type=finite,
        default=setup.delta_k_amplitude,
        metavar="X",
        help=f"peak of the δK multisine, below 0.05 (default {setup.delta_k_amplitude:g})",
    )
    s.add_argument(
        "--psi0-amplitude",
        type=finite,
        default=setup.psi0_amplitude,
        metavar="RAD",
        help=f"peak of the psi0 multisine, below 0.1 rad (default {setup.psi0_amplitude:g})",
    )
    s.add_argument(
        "--f-min-hz", type=finite, default=setup.f_min_hz, metavar="F", help=f"lowest line (default {setup.f_min_hz:g})"
    )
    s.add_argument(
        "--f-max-hz",
        type=finite,
        default=setup.f_max_hz,
        metavar="F",
        help=f"highest line, below half the stroke frequency (default {setup.f_max_hz:g})",
    )
    s.add_argument(
        "--period-cycles",
        type=int,
        default=setup.period_cycles,
        metavar="N",
        help=f"stroke cycles per period of the multisine (default {setup.period_cycles})",
    )
    s.add_argument(
        "--periods", type=int, default=setup.periods, metavar="N", help=f"periods averaged (default {setup.periods})"
    )
    s.add_argument(
        "--lines", type=int, default=setup.lines, metavar="N", help=f"excited lines per input (default {setup.lines})"
    )
    s.add_argument(
        "--seed", type=int, default=setup.seed, metavar="S", help=f"the multisines' phases (default {setup.seed})"
    )
