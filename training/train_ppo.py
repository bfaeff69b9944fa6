"""Train PPO (stable-baselines3) on a flapmav task.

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

Requires the ``train`` extra: ``pip install -e .[train]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import flapmav_env  # noqa: F401  (registers the environments)
from flapmav_env.envs.config import ppo_config
from flapmav_env.envs.sb3 import FlapMavVecEnv
from flapmav_env.study.checkpoints import load_ppo, normalizer, save_stats
from flapmav_env.study.tables import cpu_model


def load_config(path: Path, overrides: list[str]) -> dict[str, Any]:
    """The config (see :func:`flapmav_env.envs.config.ppo_config`), or the reason it is not one."""
    try:
        return ppo_config(path, overrides)
    except ValueError as e:
        raise SystemExit(str(e)) from None


def make_env(cfg: dict[str, Any], seed: int, stats: Path | None = None):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecMonitor(FlapMavVecEnv(cfg["env_id"], cfg["num_envs"], **cfg["env"]))
    venv.seed(seed)
    if stats is not None:
        return normalizer(stats, venv)
    return VecNormalize(venv, **cfg["normalize"])


def latest_checkpoint(out: Path) -> tuple[Path, Path] | None:
    """The newest checkpoint and its VecNormalize statistics, if any."""
    found = []
    for model in (out / "checkpoints").glob("model_*_steps.zip"):
        steps = int(re.search(r"model_(\d+)_steps", model.name).group(1))  # type: ignore[union-attr]
        stats = model.with_name(f"model_vecnormalize_{steps}_steps.json")
        if stats.exists():
            found.append((steps, model, stats))
    if not found:
        return None
    _, model, stats = max(found)
    return model, stats


def progress_rows(path: Path, upto: int | None) -> list[dict[str, str]]:
    """The rows of an SB3 ``progress.csv`` (up to ``upto`` environment steps, if given)."""
    if not path.exists():
        return []
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    return [r for r in rows if upto is None or int(float(r["time/total_timesteps"])) <= upto]


def write_progress(path: Path, rows: list[dict[str, str]]) -> None:
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, restval="")
        w.writeheader()
        w.writerows(rows)


def versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "flapmav": flapmav_env.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def hardware() -> str:
    return f"{cpu_model()}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}"


def train(
    cfg: dict[str, Any],
    seed: int,
    out: Path,
    resume: bool,
    progress: bool = True,
    on_checkpoint: Callable[[int, list[dict[str, str]]], None] | None = None,
) -> dict[str, Any]:
    """Trains (or continues, with ``resume``) a run into ``out``; returns its
    ``train_meta.json``. ``on_checkpoint(steps, rows)`` is called after each checkpoint is
    written, with the rows of the learning curve so far (a Tune trial reports it:
    training/tune_sweep.py)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # the environments use the other core
    set_random_seed(seed)
    start = latest_checkpoint(out) if resume else None
    if start is None:
        env = make_env(cfg, seed)
        model = PPO("MlpPolicy", env, seed=seed, verbose=0, **cfg["ppo"])
        done = 0
    else:
        model_path, stats_path = start
        try:
            env = make_env(cfg, seed, stats_path)
            model = load_ppo(
                model_path, env=env, seed=seed, observation_space=env.observation_space, action_space=env.action_space
            )
        except ValueError as e:
            raise SystemExit(f"cannot resume: {e}") from None
        done = model.num_timesteps
        print(f"resuming from {model_path} at {done} steps")
    # SB3's CSV log starts a new file; a resumed run keeps the rows up to its checkpoint.
    before = progress_rows(out / "progress.csv", done) if start is not None else []
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(
                total=cfg["total_timesteps"], initial=done, unit="step", desc=cfg["env_id"], disable=not progress
            )

        def _on_step(self) -> bool:
            self.bar.update(self.model.num_timesteps - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    every = max(1, cfg["checkpoint_every"] // cfg["num_envs"])

    class Checkpoint(BaseCallback):
        """Every ``every`` calls: the statistics, then the model, each renamed into place."""

        def _on_step(self) -> bool:
            if self.n_calls % every == 0:
                steps, folder = self.model.num_timesteps, out / "checkpoints"
                folder.mkdir(exist_ok=True)
                save_stats(env, folder / f"model_vecnormalize_{steps}_steps.json")
                self.model.save(str(folder / "partial_model.zip"))
                os.replace(folder / "partial_model.zip", folder / f"model_{steps}_steps.zip")
                if on_checkpoint is not None:
                    on_checkpoint(steps, before + progress_rows(out / "progress.csv", None))
            return True

    remaining = max(0, cfg["total_timesteps"] - done)
    t0 = time.time()
    previous = (
        json.loads((out / "train_meta.json").read_text()) if (resume and (out / "train_meta.json").exists()) else {}
    )
    model.learn(remaining, callback=CallbackList([Checkpoint(), Progress()]), reset_num_timesteps=start is None)
    wall = time.time() - t0 + previous.get("wall_time_s", 0.0) if start is not None else time.time() - t0
    model.save(str(out / "model.zip"))
    save_stats(env, out / "vecnormalize.json")
    if before:
        model.logger.close()
        write_progress(out / "progress.csv", before + progress_rows(out / "progress.csv", None))
    meta = {
        "env_id": cfg["env_id"],
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": wall,
        "hardware": hardware(),
        "versions": versions(),
        "config": cfg,
    }
    (out / "train_meta.json").write_text(json.dumps(meta, indent=2))
    env.close()
    return meta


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
    meta = train(cfg, args.seed, args.out, args.resume, progress=not args.quiet)
    print(f"trained {meta['timesteps']} steps in {meta['wall_time_s']:.0f} s; wrote {args.out}/model.zip")
    return 0


if __name__ == "__main__":
    sys.exit(main())
