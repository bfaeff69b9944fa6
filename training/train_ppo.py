"""Train PPO (stable-baselines3) on a flapmav task: ``flapmav train`` (:mod:`flapmav_env.learn.train`)
with the arguments every trainer of training/ takes (this one and train_rllib.py).

    python training/train_ppo.py --config training/configs/hover.toml --seed 0 --out training/runs/hover

- The config file (one per task in training/configs/) names the environment, the number of
  steps and environments, and the keyword arguments of the environment, of PPO and of
  VecNormalize. ``--timesteps``, ``--num-envs`` and ``--set key=value`` override it.
- Everything is seeded by ``--seed``: the environments (sub-environment i gets seed + i),
  PPO, torch.
- Checkpoints (``checkpoints/model_<steps>_steps.zip``) are written every
  ``checkpoint_every`` steps, each with its VecNormalize statistics beside it
  (``model_vecnormalize_<steps>_steps.json``). Each file is written under another name and
  renamed into place, the statistics first, so a run killed at any instant leaves only
  whole checkpoints. After an interruption (even SIGKILL), ``--resume`` continues from the
  newest checkpoint with the step counter, the optimizer and the normalisation intact,
  losing at most the steps since it, and its ``progress.csv`` keeps the rows logged before
  the checkpoint. (The random generators are seeded again on resuming, so a resumed run
  does not repeat, bit for bit, the one that was interrupted.) A truncated or corrupted
  checkpoint, or statistics for another environment, stop the resume with an error that
  names the file.
- Logs: ``progress.csv`` and tensorboard event files in the output folder, and a progress bar.
- At the end: ``model.zip``, ``vecnormalize.json`` and ``train_meta.json`` (seed, steps,
  wall time, hardware, versions, the resolved config). The statistics and the metadata are
  JSON; the model zip is read back without unpickling (:mod:`flapmav_env.study.checkpoints`).

The run itself is :func:`flapmav_env.learn.train.train`, which ``flapmav train`` runs too
(with the other learners and the evaluations against MIM).

Requires the ``train`` extra: ``pip install -e .[train]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import flapmav_env  # noqa: F401  (registers the environments)
from flapmav_env.learn.config import train_config
from flapmav_env.learn.train import hardware, latest_checkpoint, progress_rows, train, versions, write_progress

__all__ = [
    "add_arguments",
    "config_of",
    "hardware",
    "latest_checkpoint",
    "load_config",
    "progress_rows",
    "train",
    "versions",
    "write_progress",
]


def load_config(path: Path, overrides: list[str]) -> dict[str, Any]:
    """The config (see :func:`flapmav_env.learn.config.train_config`), or the reason it is not one."""
    try:
        return train_config(path, overrides)
    except ValueError as e:
        raise SystemExit(str(e)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments every trainer of training/ takes (this one and train_rllib.py)."""
    parser.add_argument("--config", type=Path, required=True, help="training/configs/<task>.toml")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="output folder (logs, checkpoints, the policy)")
    parser.add_argument("--timesteps", type=int, help="override total_timesteps")
    parser.add_argument("--num-envs", type=int, help="override num_envs")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key, e.g. ppo.n_steps=256"
    )
    parser.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def config_of(args: argparse.Namespace) -> dict[str, Any]:
    """The config the arguments of :func:`add_arguments` ask for."""
    cfg = load_config(args.config, args.set)
    if args.timesteps is not None:
        cfg["total_timesteps"] = args.timesteps
    if args.num_envs is not None:
        cfg["num_envs"] = args.num_envs
    return cfg


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    cfg = config_of(args)
    try:
        meta = train(cfg, args.seed, args.out, args.resume, progress=not args.quiet)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    print(f"trained {meta['timesteps']} steps in {meta['wall_time_s']:.0f} s; wrote {args.out}/model.zip")
    return 0


if __name__ == "__main__":
    sys.exit(main())
