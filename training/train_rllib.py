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

Requires the ``scale`` extra (Ray RLlib) on top of ``train``: ``pip install -e .[train,scale]``.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from train_ppo import add_arguments, config_of, hardware, load_config, progress_rows, versions, write_progress  # noqa: F401 (load_config: tests call it here)

import flapmav_env  # noqa: F401  (registers the environments)
from flapmav_env.envs import rllib

CHECKPOINT = "checkpoint"
PROGRESS = "flapmav_progress.json"  # in a checkpoint: its steps and the wall time up to it

#: progress.csv's columns: SB3's name -> where RLlib's result holds the same quantity.
COLUMNS: dict[str, tuple[str, ...]] = {
    "time/total_timesteps": ("env_runners", "num_env_steps_sampled_lifetime"),
    "time/iterations": ("training_iteration",),
    "time/time_elapsed": ("time_total_s",),  # replaced by the wall time summed over resumes
    "rollout/ep_rew_mean": ("env_runners", "episode_return_raw"),
    "rollout/ep_len_mean": ("env_runners", "episode_len_mean"),
    "rollout/ep_rew_scaled_mean": ("env_runners", "episode_return_mean"),
    "train/policy_gradient_loss": ("learners", "default_policy", "policy_loss"),
    "train/value_loss": ("learners", "default_policy", "vf_loss"),
    "train/loss": ("learners", "default_policy", "total_loss"),
    "train/entropy": ("learners", "default_policy", "entropy"),
    "train/explained_variance": ("learners", "default_policy", "vf_explained_var"),
}


COUNTS = ("time/total_timesteps", "time/iterations")


def _get(result: dict[str, Any], path: tuple[str, ...]) -> Any:
    for key in path:
        if not isinstance(result, dict) or key not in result:
            return None
        result = result[key]
    return result


def progress_row(result: dict[str, Any]) -> dict[str, str]:
    """One row of progress.csv from an RLlib result (blank where RLlib has no value yet)."""
    row = {}
    for column, path in COLUMNS.items():
        value = _get(result, path)
        if value is None or not math.isfinite(float(value)):
            row[column] = ""
        else:
            row[column] = str(int(value)) if column in COUNTS else repr(float(value))
    if row["rollout/ep_rew_mean"] == "":  # rewards not scaled: RLlib's return is the raw one
        row["rollout/ep_rew_mean"] = row["rollout/ep_rew_scaled_mean"]
    return row


def save(algo: Any, out: Path, steps: int, wall_time_s: float) -> None:
    """RLlib's checkpoint into ``out/checkpoint``, replacing the previous one only once the
    new one is complete (a run killed while saving keeps ``checkpoint.old``)."""
    new, current, old = out / f"{CHECKPOINT}.new", out / CHECKPOINT, out / f"{CHECKPOINT}.old"
    shutil.rmtree(new, ignore_errors=True)
    algo.save_to_path(str(new))
    (new / PROGRESS).write_text(json.dumps({"timesteps": steps, "wall_time_s": wall_time_s}))
    shutil.rmtree(old, ignore_errors=True)
    if current.exists():
        current.rename(old)
    new.rename(current)
    shutil.rmtree(old, ignore_errors=True)


def latest_checkpoint(out: Path) -> tuple[Path, dict[str, Any]] | None:
    """The checkpoint to resume from and its steps and wall time so far, if any."""
    for path in (out / CHECKPOINT, out / f"{CHECKPOINT}.old"):
        if (path / PROGRESS).exists():
            try:
                so_far = json.loads((path / PROGRESS).read_text())
                return path, {"timesteps": int(so_far["timesteps"]), "wall_time_s": float(so_far["wall_time_s"])}
            except (ValueError, KeyError, TypeError) as e:
                raise ValueError(
                    f"{path / PROGRESS}: not a checkpoint's progress record ({e}); truncated or corrupted?"
                ) from None
    return None


def train(
    cfg: dict[str, Any],
    seed: int,
    out: Path,
    resume: bool,
    env_runners: int = 0,
    progress: bool = True,
    on_checkpoint: Callable[[int, list[dict[str, str]]], None] | None = None,
) -> dict[str, Any]:
    """Trains (or continues) a run into ``out``; returns its ``train_meta.json``. Ray must
    be initialised (:func:`main` does it). ``on_checkpoint(steps, rows)`` is called after
    each checkpoint is written, with the learning curve so far (as in train_ppo.py)."""
    import ray
    import torch
    from tqdm import tqdm

    out = out.resolve()  # RLlib saves to URIs: a relative path has no scheme
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # the learner's; the environments use the other core
    algo = rllib.build_algorithm(cfg, seed, env_runners)
    start = latest_checkpoint(out) if resume else None
    if start is None:
        done, rows, previous_wall = 0, [], 0.0
    else:
        path, so_far = start
        try:
            algo.restore_from_path(str(path))
        except Exception as e:  # Ray's own errors, of many types, for a damaged checkpoint
            algo.stop()
            first = str(e).strip().splitlines()[0] if str(e).strip() else ""
            raise ValueError(
                f"{path}: cannot restore this RLlib checkpoint ({type(e).__name__}: {first}); truncated or corrupted?"
            ) from None
        done, previous_wall = int(so_far["timesteps"]), float(so_far["wall_time_s"])
        rows = progress_rows(out / "progress.csv", done)
        print(f"resuming from {path} at {done} steps")
    total, every = cfg["total_timesteps"], cfg["checkpoint_every"]
    steps, next_save = done, (done // every + 1) * every
    t0 = time.time()
    with tqdm(total=total, initial=done, unit="step", desc=f"{cfg['env_id']} (RLlib)", disable=not progress) as bar:
        while steps < total:
            result = algo.train()
            steps = int(_get(result, COLUMNS["time/total_timesteps"]))
            rows.append(progress_row(result) | {"time/time_elapsed": repr(previous_wall + time.time() - t0)})
            write_progress(out / "progress.csv", rows)
            bar.update(steps - bar.n)
            if steps >= next_save or steps >= total:
                save(algo, out, steps, previous_wall + time.time() - t0)
                if on_checkpoint is not None:
                    on_checkpoint(steps, rows)
                next_save = (steps // every + 1) * every
    nodes = rllib.node_ids(algo)
    algo.stop()
    meta = {
        "trainer": "rllib",
        "env_id": cfg["env_id"],
        "seed": seed,
        "timesteps": steps,
        "wall_time_s": previous_wall + time.time() - t0,
        "env_runners": env_runners,
        "env_runner_nodes": nodes,
        "ray_nodes": len(ray.nodes()),
        "hardware": hardware(),
        "versions": versions() | {"ray": ray.__version__},
        "config": cfg,
    }
    (out / "train_meta.json").write_text(json.dumps(meta, indent=2))
    return meta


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
