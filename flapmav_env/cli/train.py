"""``flapmav train``: a training run from a training config, with any learner of
:data:`flapmav_env.learn.learners.LEARNERS` (:mod:`flapmav_env.learn.train`, and
:mod:`flapmav_env.learn.rllib` for RLlib's PPO): checkpoints, ``--resume``, evaluations
against MIM (time-to-MIM) and a progress bar. Needs the ``train`` extra (``jax`` for the
SBX learners, ``scale`` for RLlib's).

RLlib's PPO runs on a Ray started here for the run and shut down after it: on this machine
only (loopback, no dashboard), with every core for its actors, so that ``--env-runners``
up to the core count can start. Joining a cluster is training/train_rllib.py's
``--address``."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..learn.learners import LEARNERS
from .common import CliError

#: The learners this command runs.
ALGOS = tuple(LEARNERS)


def cmd_train(args: argparse.Namespace) -> None:
    from ..learn.config import train_config
    from ..learn.learners import LEARNERS
    from ..learn.train import train

    overrides = list(args.set)
    if args.algo is not None:
        overrides.append(f'algo="{args.algo}"')
    if args.timesteps is not None:
        overrides.append(f"total_timesteps={args.timesteps}")
    if args.num_envs is not None:
        overrides.append(f"num_envs={args.num_envs}")
    if args.max_wall_s is not None:
        overrides.append(f"max_wall_s={args.max_wall_s}")
    if args.eval_every is not None:
        overrides.append(f"eval.every_steps={args.eval_every}")
    if args.stop_at_mim:
        overrides.append("eval.stop_at_mim=true")
    try:
        cfg = train_config(args.config, overrides)
    except (OSError, ValueError) as e:
        raise CliError(f"--config = {str(args.config)!r}: {e}") from None
    if cfg["algo"] not in ALGOS:
        raise CliError(f"algo = {cfg['algo']!r}: flapmav train runs {', '.join(ALGOS)}")
    if args.env_runners is not None and cfg["algo"] != "rllib-ppo":
        raise CliError(
            f"--env-runners = {args.env_runners}: only for --algo rllib-ppo (algo = {cfg['algo']!r} samples in this process)"
        )
    try:
        LEARNERS[cfg["algo"]].load()
    except ImportError as e:
        raise CliError(str(e)) from None
    if cfg["algo"] == "rllib-ppo":
        meta = _train_rllib(cfg, args)
    else:
        meta = train(cfg, args.seed, Path(args.out), resume=args.resume, progress=not args.quiet)
    line = f"trained {meta['algo']} for {meta['timesteps']:,} steps in {meta['wall_time_s']:.1f} s"
    if "time_to_mim" in meta:
        t = meta["time_to_mim"]
        if t["reached"]:
            line += f"; reached MIM's level on {t['task']} at {t['steps']:,} steps, {t['wall_s']:.1f} s after the start"
        else:
            line += f"; did not reach MIM's level on {t['task']}"
    print(line)
    policy = "checkpoint/" if meta.get("trainer") == "rllib" else "model.zip, vecnormalize.json"
    print(f"wrote {args.out}/{policy}, train_meta.json" + (", evaluations.csv" if "time_to_mim" in meta else ""))


def _train_rllib(cfg: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    """The run of RLlib's PPO, on a local Ray started for it (see the module docs)."""
    import ray

    from ..learn.rllib import train

    cores = os.cpu_count() or 1
    runners = 0 if args.env_runners is None else args.env_runners
    if not 0 <= runners <= cores:
        raise CliError(
            f"--env-runners = {runners} is outside the allowed range [0, {cores}] (one core each, {cores} here)"
        )
    if runners and cfg["num_envs"] % runners:
        raise CliError(
            f"--env-runners = {runners}: num_envs = {cfg['num_envs']} must be a multiple of it (each runner steps its share)"
        )
    ray.init(_node_ip_address="127.0.0.1", include_dashboard=False, num_cpus=cores, log_to_driver=False)
    try:
        return train(cfg, args.seed, Path(args.out), resume=args.resume, env_runners=runners, progress=not args.quiet)
    finally:
        ray.shutdown()


def add_parser(add: Callable[..., argparse.ArgumentParser]) -> None:
    p = add(
        "train",
        cmd_train,
        "Train a policy (SB3's PPO, SAC or TD3, SBX's, or RLlib's PPO) from a training config, with checkpoints, resume and evaluations against MIM.",
        config=False,
    )
    p.add_argument(
        "--config", type=Path, required=True, metavar="FILE", help="a training config (training/configs/*.toml)"
    )
    p.add_argument("--algo", choices=ALGOS, help="the learner (default: the config's algo, else ppo)")
    p.add_argument("--seed", type=int, default=0, help="seeds the environments, the learner and torch (default 0)")
    p.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="output folder (logs, checkpoints, the policy)"
    )
    p.add_argument("--timesteps", type=int, metavar="N", help="override total_timesteps")
    p.add_argument("--num-envs", type=int, metavar="N", help="override num_envs")
    p.add_argument(
        "--max-wall-s", type=int, metavar="S", help="override max_wall_s: stop (and save) S seconds after the start"
    )
    p.add_argument("--eval-every", type=int, metavar="STEPS", help="override eval.every_steps (0: no evaluations)")
    p.add_argument(
        "--env-runners",
        type=int,
        metavar="N",
        help="rllib-ppo only: Ray actors that sample, each stepping num_envs / N vehicles (default 0: this process)",
    )
    p.add_argument("--stop-at-mim", action="store_true", help="stop at the first evaluation that reaches MIM's level")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key, e.g. ppo.n_steps=256"
    )
    p.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
