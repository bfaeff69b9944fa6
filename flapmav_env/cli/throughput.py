"""``flapmav bench-scale``: RLlib's sampling with 0, 1, 2 ... env runners against SB3 on one
training config (:mod:`flapmav_env.benchmark.scale`: ``scale.csv`` and ``scale.md``).

``flapmav bench-throughput``: the measurement (:mod:`flapmav_env.benchmark.throughput`,
which writes ``throughput.csv`` and ``throughput.md``), then ``throughput.png``
(:mod:`flapmav_env.plots.throughput`); with ``--ppo-config``, the PPO profile
(:mod:`flapmav_env.benchmark.ppo_profile`: ``ppo_profile.csv`` and ``ppo_profile.md``) and
the same PPO at every library default against torch and the environment on one thread
(``ppo_defaults.csv`` and ``ppo_defaults.md``).

``flapmav bench-core --base REV``: the Rust core at a git revision against this tree's,
under this tree's Python, the two taking turns (:mod:`flapmav_env.benchmark.core_pair`:
``core_pair.csv`` and ``core_pair.md``)."""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from ..benchmark import core_pair, ppo_profile, scale
from ..benchmark.throughput import BATCHES, default_substeps, run, sb3_available
from ..learn.config import train_config
from ..plots.throughput import plot_throughput
from ..study.tables import write_csv, write_versions
from .common import CliError

#: The throughput issue's bound on the environment's share of PPO's wall time.
TARGET_ENV_SHARE = 0.15
#: The issue's bound on PPO at every library default (torch's threads and the environment's),
#: as a fraction of the steps/s of the best thread setting.
TARGET_DEFAULTS = 0.95


def cmd_bench_throughput(args: argparse.Namespace) -> None:
    out = Path(args.out)
    batches = tuple(b for b in BATCHES if b <= args.max_batch)
    if not batches:
        raise CliError(f"--max-batch = {args.max_batch} is below the smallest batch, 1")
    if args.repeats < 1:
        raise CliError(f"--repeats = {args.repeats} is outside the allowed range [1, inf)")
    if args.budget <= 0:
        raise CliError(f"--budget = {args.budget} is outside the allowed range (0, inf) s")
    cfg = None
    if args.ppo_config is not None:
        if not sb3_available():
            raise CliError("--ppo-config needs the train extra (pip install -e .[train])")
        try:
            cfg = train_config(args.ppo_config)
        except (OSError, ValueError) as e:
            raise CliError(f"--ppo-config = {args.ppo_config!r}: {e}") from None
        if any(n < 1 for n in args.ppo_envs):
            raise CliError(f"--ppo-envs = {args.ppo_envs} must all be in the allowed range [1, inf)")
        if args.ppo_rounds < 1:
            raise CliError(f"--ppo-rounds = {args.ppo_rounds} is outside the allowed range [1, inf)")
    rows = run(out, batches=batches, budget=args.budget, repeats=args.repeats, progress=not args.quiet)
    plot_throughput(rows, default_substeps(), out / "throughput.png")
    print((out / "throughput.md").read_text(), end="")
    print(f"wrote {out}/throughput.csv, .md and .png")
    if cfg is not None:
        counts = [cfg["num_envs"], *(n for n in args.ppo_envs if n != cfg["num_envs"])]
        profiles = [ppo_profile.profile(cfg, n) for n in counts]
        write_csv(out / "ppo_profile.csv", profiles, ppo_profile.PPO_COLUMNS)
        (out / "ppo_profile.md").write_text(ppo_profile.markdown(profiles, TARGET_ENV_SHARE))
        print((out / "ppo_profile.md").read_text(), end="")
        print(f"wrote {out}/ppo_profile.csv and .md")
        settings = ppo_profile.defaults(cfg, rounds=args.ppo_rounds, progress=not args.quiet)
        write_csv(out / "ppo_defaults.csv", settings, ppo_profile.DEFAULTS_COLUMNS)
        (out / "ppo_defaults.md").write_text(ppo_profile.markdown_defaults(settings, TARGET_DEFAULTS))
        print((out / "ppo_defaults.md").read_text(), end="")
        print(f"wrote {out}/ppo_defaults.csv and .md")
    print(f"wrote {write_versions(out)}")


def cmd_bench_core(args: argparse.Namespace) -> None:
    if args.rounds < 1:
        raise CliError(f"--rounds = {args.rounds} is outside the allowed range [1, inf)")
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise CliError(f"--seconds = {args.seconds} is outside the allowed range (0, inf) s")
    cfg = None
    if args.ppo_config is not None:
        try:
            cfg = train_config(args.ppo_config)
        except (OSError, ValueError) as e:
            raise CliError(f"--ppo-config = {str(args.ppo_config)!r}: {e}") from None
    out = Path(args.out)
    with tempfile.TemporaryDirectory(prefix="flapmav-core-pair-") as work:
        try:
            base = core_pair.build_base(args.base, Path(work), progress=not args.quiet)
        except ValueError as e:
            raise CliError(f"--base: {e}") from None
        rows = core_pair.run(
            args.base, base, cfg=cfg, rounds=args.rounds, seconds=args.seconds, progress=not args.quiet
        )
    write_csv(out / "core_pair.csv", rows, core_pair.COLUMNS)
    (out / "core_pair.md").write_text(core_pair.markdown(rows))
    print((out / "core_pair.md").read_text(), end="")
    print(f"wrote {out}/core_pair.csv and .md")


def cmd_bench_scale(args: argparse.Namespace) -> None:
    if args.iterations < 1:
        raise CliError(f"--iterations = {args.iterations} is outside the allowed range [1, inf)")
    if any(n < 0 for n in args.env_runners):
        raise CliError(f"--env-runners = {args.env_runners} must all be in the allowed range [0, inf)")
    try:
        import ray
    except ImportError:
        raise CliError("bench-scale needs the scale extra (pip install -e .[train,scale])") from None
    try:
        cfg = train_config(args.ppo_config)
    except (OSError, ValueError) as e:
        raise CliError(f"--ppo-config = {str(args.ppo_config)!r}: {e}") from None
    out = Path(args.out)
    ray.init(include_dashboard=False, log_to_driver=False)
    try:
        rows = [scale.rllib(cfg, n, args.iterations) for n in args.env_runners]
    finally:
        ray.shutdown()
    rows.append(scale.sb3(cfg, args.iterations))
    write_csv(out / "scale.csv", rows, scale.COLUMNS)
    (out / "scale.md").write_text(scale.markdown(rows, cfg["env_id"]))
    print((out / "scale.md").read_text(), end="")
    print(f"wrote {out}/scale.csv and .md")
