"""Training with RLlib's PPO (Ray's new API stack): the row ``rllib-ppo`` of
:data:`flapmav_env.learn.learners.LEARNERS`, which has an interface of its own (an
``Algorithm`` trained an iteration at a time, not SB3's ``learn`` with callbacks), so it has
a loop of its own here, with what :mod:`flapmav_env.learn.train` gives the other learners.
``flapmav train --algo rllib-ppo`` and ``training/train_rllib.py`` run :func:`train`.

- **The run.** The config (:func:`flapmav_env.learn.config.train_config`) becomes RLlib's
  ``PPOConfig`` (:func:`flapmav_env.envs.rllib.algorithm_config`): the same environment,
  the same network, the ``[ppo]`` section under RLlib's names, SB3's observation and reward
  normalisation. ``env_runners`` Ray actors sample, each stepping its share of the
  ``num_envs`` vehicles in one Rust call (0: this process samples). Ray must be
  initialised by the caller, which knows whether to start a local Ray or join a cluster.
- **Seeds.** ``seed`` seeds RLlib's torch and runners, and every vehicle of every runner
  from a stream of its own (:func:`flapmav_env.envs.rllib.runner_seeds`). Sampling in this
  process, a rerun gives the same bits on any thread count; with remote env runners that
  was not checked.
- **Threads.** The learner computes on one thread, as in :mod:`flapmav_env.learn.train`:
  the environments have the other cores.
- **Checkpoints.** RLlib's checkpoint goes to ``checkpoint/`` every ``checkpoint_every``
  steps, before each evaluation, and at the end; the new one is written beside the old and
  swapped in once complete, so a run killed at any instant leaves a whole one. ``resume``
  continues from it with the step counter, the optimizer, the observation filter and the
  ``progress.csv`` rows and evaluations up to it.
- **Evaluations.** With ``eval.every_steps``, after the first iteration that reaches each
  multiple of it, and at the end, the policy flies the evaluation maneuver
  (:mod:`flapmav_env.learn.evaluation`); rows to ``evaluations.csv``, and with
  ``eval.stop_at_mim`` training stops at the first that reaches MIM's level. The policy
  evaluated is the checkpoint just written, read by :class:`flapmav_env.envs.rllib.RLlibPolicy`,
  the code ``flapmav evaluate`` scores the final policy with: what is evaluated during
  training is what would be evaluated after it. The save counts in the evaluation's time.
- **Wall time.** Training stops (and saves) after the first iteration that ends
  ``max_wall_s`` seconds or more after the process's start: an iteration is not cut short.
- **Logs and results.** ``progress.csv``, one row per iteration, with SB3's column names
  where the quantity is the same (:data:`COLUMNS`), so that the plots read either; a
  progress bar (steps, steps/s, the latest evaluation); and ``train_meta.json``
  (``"trainer": "rllib"``, which ``flapmav evaluate`` reads to load the policy with RLlib;
  the seed, steps, the times of :mod:`flapmav_env.learn.train`'s meta, the env runners'
  Ray nodes, hardware, versions, the resolved config, time-to-MIM).

Needs the ``scale`` extra (Ray RLlib) on top of ``train``.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..envs.rllib import RLlibPolicy, build_algorithm, node_ids
from ..study.tables import write_csv
from .evaluation import CURVE_COLUMNS, PROCESS_START
from .train import eval_config, evaluator_of, hardware, postfix, progress_rows, time_to_mim, versions, write_progress

__all__ = ["CHECKPOINT", "COLUMNS", "PROGRESS", "latest_checkpoint", "progress_row", "save", "train", "unsmoothed"]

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

#: Where an iteration's result (and the algorithm's metrics) hold RLlib's timer of the
#: sampling: the env runners stepping the environments and the policy choosing the actions.
SAMPLING_TIMER = ("timers", "env_runner_sampling_timer")

#: The coefficient of the moving average RLlib reports its timers as (the default of
#: ``MetricsLogger.log_time``): EMA <- (1 - c) EMA + c x the iteration's time.
EMA_COEFF = 0.01

#: The ``algo`` of a config this trains: RLlib's PPO reads the ``[ppo]`` section, so a
#: config written for SB3's PPO (which says nothing, or ``ppo``) trains here as it is.
ALGOS = ("ppo", "rllib-ppo")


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


def unsmoothed(previous: float, current: float, coeff: float = EMA_COEFF) -> float:
    """The value that moved an exponential moving average from ``previous`` to ``current``
    (``previous`` NaN: none yet, the average is the first value)."""
    if math.isnan(previous):
        return current
    return (current - (1.0 - coeff) * previous) / coeff


def _restore(algo: Any, path: Path) -> None:
    try:
        algo.restore_from_path(str(path))
    except Exception as e:  # Ray's own errors, of many types, for a damaged checkpoint
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise ValueError(
            f"{path}: cannot restore this RLlib checkpoint ({type(e).__name__}: {first}); truncated or corrupted?"
        ) from None


def train(
    cfg: dict[str, Any],
    seed: int,
    out: Path,
    resume: bool = False,
    env_runners: int = 0,
    progress: bool = True,
    on_checkpoint: Callable[[int, list[dict[str, str]]], None] | None = None,
) -> dict[str, Any]:
    """Trains (or continues, with ``resume``) a run of ``cfg`` into ``out`` with
    ``env_runners`` sampling actors; returns its ``train_meta.json``. Ray must be
    initialised. ``on_checkpoint(steps, rows)`` is called after each periodic and final
    checkpoint (not those written for an evaluation), with the learning curve so far (a
    Tune trial reports it: training/tune_sweep.py)."""
    import ray
    import torch
    from tqdm import tqdm

    if cfg.get("algo", "ppo") not in ALGOS:
        raise ValueError(f"algo = {cfg['algo']!r}: RLlib trains PPO ({', '.join(ALGOS)})")
    out = Path(out).resolve()  # RLlib saves to URIs: a relative path has no scheme
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)  # the learner's; the environments use the other cores
    start = latest_checkpoint(out) if resume else None
    algo = build_algorithm(cfg, seed, env_runners)
    try:
        if start is None:
            done, rows, previous_wall = 0, [], 0.0
        else:
            path, so_far = start
            _restore(algo, path)
            done, previous_wall = int(so_far["timesteps"]), float(so_far["wall_time_s"])
            rows = progress_rows(out / "progress.csv", done)
            print(f"resuming from {path} at {done} steps")
        ev_cfg = eval_config(cfg)
        evaluator = evaluator_of(cfg, out, done if start is not None else None)

        total, every = cfg["total_timesteps"], cfg["checkpoint_every"]
        steps, saved_at = done, done if start is not None else None
        next_save = (done // every + 1) * every
        next_eval = (done // ev_cfg["every_steps"] + 1) * ev_cfg["every_steps"] if evaluator is not None else None
        env_s, stop = 0.0, False
        # RLlib times each iteration's sampling but reports a moving average of those times
        # (restored with a checkpoint): each iteration's own is read back from the average's
        # step (the sum of the averages would weigh the first, slow iterations ~100 times).
        smoothed = float(algo.metrics.peek(SAMPLING_TIMER, default=math.nan))
        t0 = time.time()

        def checkpoint() -> None:
            nonlocal saved_at
            save(algo, out, steps, previous_wall + time.time() - t0)
            saved_at = steps

        def act_of() -> Callable[[np.ndarray], np.ndarray]:
            # Called inside the evaluator's clock, so that the save counts as evaluation time.
            if saved_at != steps:
                checkpoint()
            policy = RLlibPolicy(out / CHECKPOINT)
            return lambda obs: policy.predict(obs)[0]

        bar = tqdm(total=total, initial=done, unit="step", desc=f"{cfg['env_id']} (RLlib)", disable=not progress)

        def evaluate() -> bool:
            assert evaluator is not None
            r = evaluator(steps, act_of)
            write_csv(out / "evaluations.csv", evaluator.rows, CURVE_COLUMNS)
            bar.set_postfix_str(postfix(r, evaluator))
            return bool(ev_cfg["stop_at_mim"] and r["reached"])

        with bar:
            while steps < total and not stop:
                result = algo.train()
                steps = int(_get(result, COLUMNS["time/total_timesteps"]))
                # The sampling's time: the environments', and the runners' inference too
                # (SB3's env_s is the environments' alone).
                current = _get(result, SAMPLING_TIMER)
                if current is not None:
                    env_s += unsmoothed(smoothed, float(current))
                    smoothed = float(current)
                rows.append(progress_row(result) | {"time/time_elapsed": repr(previous_wall + time.time() - t0)})
                write_progress(out / "progress.csv", rows)
                bar.update(steps - bar.n)
                if steps >= next_save or steps >= total:
                    checkpoint()
                    if on_checkpoint is not None:
                        on_checkpoint(steps, rows)
                    next_save = (steps // every + 1) * every
                if next_eval is not None and steps >= next_eval:
                    next_eval = (steps // ev_cfg["every_steps"] + 1) * ev_cfg["every_steps"]
                    stop = evaluate()
                if cfg.get("max_wall_s", 0) and time.time() - PROCESS_START >= cfg["max_wall_s"]:
                    stop = True
            if evaluator is not None and not stop and (not evaluator.rows or evaluator.rows[-1]["steps"] < steps):
                evaluate()
        learn_s = time.time() - t0
        if saved_at != steps:  # stopped (MIM's level, the wall time) between checkpoints
            checkpoint()
            if on_checkpoint is not None:
                on_checkpoint(steps, rows)
        nodes = node_ids(algo)
    finally:
        algo.stop()
    meta: dict[str, Any] = {
        "trainer": "rllib",
        "env_id": cfg["env_id"],
        "algo": "rllib-ppo",
        "seed": seed,
        "timesteps": steps,
        "wall_time_s": previous_wall + time.time() - t0,
        "process_s": time.time() - PROCESS_START,
        # This process's: its training time (learn), and in it the sampling's and the
        # evaluations' (the learner's is the rest).
        "learn_s": learn_s,
        "env_s": env_s,
        "eval_s": evaluator.eval_s if evaluator is not None else 0.0,
        "env_runners": env_runners,
        "env_runner_nodes": nodes,
        "ray_nodes": len(ray.nodes()),
        "hardware": hardware(),
        "versions": versions() | {"ray": ray.__version__},
        "config": cfg,
    }
    if evaluator is not None:
        meta["time_to_mim"] = time_to_mim(evaluator)
    (out / "train_meta.json").write_text(json.dumps(meta, indent=2))
    return meta
