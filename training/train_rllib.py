"""Train PPO with RLlib (Ray's new API stack) on a flapmav task, from the same config files
as training/train_ppo.py.

    python training/train_rllib.py --config training/configs/hover.toml --seed 0 --out training/runs/hover_rllib

- The config (training/configs/*.toml, :func:`flapmav_env.learn.config.train_config`) is turned into
  RLlib's ``PPOConfig`` by :func:`flapmav_env.envs.rllib.algorithm_config`: the same environment,
  the same network, SB3's hyperparameters under RLlib's names, SB3's observation and reward
  normalisation. ``--timesteps``, ``--num-envs`` and ``--set key=value`` override it.
- ``--env-runners N`` samples in N Ray actors, each stepping its share of the ``num_envs``
  vehicles in one Rust call (0, the default, samples in this process). ``--address`` joins a
  running Ray cluster (``auto``, or ``host:port``); without it a local Ray is started.
- Seeded by ``--seed``: RLlib's torch and runner seeds, and every vehicle of every runner from
  its own stream (:func:`flapmav_env.envs.rllib.runner_seeds`). Sampling in this process (no env
  runners), a rerun gives the same bits, whatever the environment's thread count (checked on
  the hover config, seed 0, 2M steps: this script and a Tune trial of it with another thread
  count trained the same policy). With remote env runners that was not checked.
- Every ``checkpoint_every`` environment steps, and at the end, RLlib's checkpoint is written
  to ``checkpoint/`` (the previous one is kept until the new one is complete). ``--resume``
  continues from it with the step counter, the optimizer, the observation filter and the
  ``progress.csv`` rows up to it.
- Logs: ``progress.csv``, one row per iteration, with SB3's column names where the quantity is
  the same (``time/total_timesteps``, ``rollout/ep_rew_mean`` in the environment's reward
  units, ``train/value_loss`` ...), so training/plot_learning.py reads it; and a progress bar.
- At the end: ``checkpoint/`` and ``train_meta.json`` (``"trainer": "rllib"``, the seed, steps,
  wall time, the env runners' Ray nodes, hardware, versions, the resolved config).
  ``flapmav evaluate --policy OUT`` scores it like an SB3 policy.

The run itself is :func:`flapmav_env.learn.rllib.train`, which ``flapmav train --algo
rllib-ppo`` runs too (with the evaluations against MIM of the config's ``[eval]``); this
script starts Ray, or joins a cluster (``--address``), around it.

Requires the ``scale`` extra (Ray RLlib) on top of ``train``: ``pip install -e .[train,scale]``.
"""

from __future__ import annotations

import argparse
import sys

from train_ppo import add_arguments, config_of, load_config

import flapmav_env  # noqa: F401  (registers the environments)
from flapmav_env.learn.rllib import (
    CHECKPOINT,
    COLUMNS,
    PROGRESS,
    latest_checkpoint,
    progress_row,
    save,
    train,
)

# What the tests and training/'s other scripts import from here.
__all__ = [
    "CHECKPOINT",
    "COLUMNS",
    "PROGRESS",
    "latest_checkpoint",
    "load_config",
    "main",
    "progress_row",
    "save",
    "train",
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    parser.add_argument("--env-runners", type=int, default=0, help="Ray actors that sample (0: sample in this process)")
    parser.add_argument(
        "--address", help="a running Ray cluster to join (auto, or host:port); default: start a local one"
    )
    args = parser.parse_args(argv)
    if args.env_runners < 0:
        parser.error(f"--env-runners = {args.env_runners} must be >= 0")
    cfg = config_of(args)
    import ray

    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    try:
        meta = train(cfg, args.seed, args.out, args.resume, args.env_runners, progress=not args.quiet)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    finally:
        ray.shutdown()
    print(f"trained {meta['timesteps']} steps in {meta['wall_time_s']:.0f} s with RLlib; wrote {args.out}/{CHECKPOINT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
