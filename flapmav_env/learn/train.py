"""Training with any learner of SB3's interface (:data:`flapmav_env.learn.learners.LEARNERS`):
SB3's PPO, SAC and TD3, and SBX's (SB3's JAX port). ``flapmav train`` and
``training/train_ppo.py`` run :func:`train`.

- **The run.** The config (:func:`flapmav_env.learn.config.train_config`) names the
  environment, the learner (``algo``) and its keyword arguments (the learner's own
  section). The environments are ``num_envs`` vehicles of one native vector env behind
  the SB3 adapter (:class:`flapmav_env.envs.sb3.FlapMavVecEnv`), with ``VecMonitor`` and
  ``VecNormalize`` (``[normalize]``).
- **Seeds.** ``seed`` seeds the environments (sub-environment i gets seed + i), the
  learner and torch.
- **Threads.** The learner computes on one thread (torch's ``set_num_threads(1)``; for
  JAX, XLA's CPU client on one thread, set before JAX is first imported), the
  environments on every core: the same arithmetic on any machine, so a seed gives the
  same policy everywhere.
- **Checkpoints** (``checkpoints/model_<steps>_steps.zip``) every ``checkpoint_every``
  steps, with the ``VecNormalize`` statistics beside them (JSON) and, for the learners
  with a replay buffer, the buffer (``replay_<steps>_steps.npz``, plain arrays). Each file
  is written under another name and renamed into place, the model last, so a run killed at
  any instant leaves only whole checkpoints. ``resume`` continues from the newest one with
  the step counter, the optimizer, the normalisation and the replay buffer. SB3's PPO is
  read back without unpickling anything (:func:`flapmav_env.study.checkpoints.load_ppo`);
  the other learners' zips hold pickled objects (SBX's weights among them) and are read by
  the library's own ``load``: resume only runs you made.
- **The critic's warm-up.** With ``critic_warmup_steps``, a residual PPO policy (its
  mean's output layer, at zero, and the log standard deviation) is held for the first so many steps while the
  value function learns (:func:`hold_policy`): a residual policy keeps flying its baseline
  until its advantages are read from a trained critic rather than a random one, which
  otherwise drives its correction far from zero in the first updates.
- **Evaluations.** With ``eval.every_steps``, the policy flies the evaluation maneuver
  (:mod:`flapmav_env.learn.evaluation`) every so many steps and at the end; the rows go to
  ``evaluations.csv``, and with ``eval.stop_at_mim`` training stops at the first that
  reaches MIM's level (time-to-MIM).
- **Logs and results.** ``progress.csv`` (SB3's logger), a progress bar (steps, steps/s,
  the latest evaluation, the time so far), and at the end ``model.zip``,
  ``vecnormalize.json`` and ``train_meta.json`` (seed, steps, wall time, hardware,
  versions, the resolved config, time-to-MIM).

Needs the ``train`` extra (and ``jax`` for the SBX learners).
"""

from __future__ import annotations

import csv
import json
import os
import platform
import re
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._core import __version__
from ..envs.sb3 import FlapMavVecEnv
from ..study.checkpoints import load_ppo, normalizer, save_stats
from ..study.evaluation import policy_env
from ..study.tables import cpu_model, write_csv
from .config import TRAIN_DEFAULTS
from .evaluation import CURVE_COLUMNS, PROCESS_START, Evaluator, eval_task, mim_level
from .learners import Learner, learner

__all__ = [
    "eval_config",
    "evaluator_of",
    "hardware",
    "latest_checkpoint",
    "postfix",
    "progress_rows",
    "time_to_mim",
    "timed",
    "train",
    "versions",
    "write_progress",
]


def timed(venv: Any) -> Any:
    """``venv`` with a clock (``.seconds``) of the time spent in it (reset and stepping)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class Timed(VecEnvWrapper):
        def __init__(self, venv: Any):
            super().__init__(venv)
            self.seconds = 0.0

        def reset(self) -> Any:
            t0 = time.perf_counter()
            out = self.venv.reset()
            self.seconds += time.perf_counter() - t0
            return out

        def step_async(self, actions: Any) -> None:
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            self.seconds += time.perf_counter() - t0

        def step_wait(self) -> Any:
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            self.seconds += time.perf_counter() - t0
            return out

    return Timed(venv)


def make_env(cfg: dict[str, Any], seed: int, stats: Path | None = None) -> Any:
    """The training environments of ``cfg``, normalised (from ``stats`` when resuming);
    the wrapper under ``VecNormalize`` (``.venv``) clocks the time spent in the
    environments (the SB3 adapter and ``VecMonitor``: ``.venv.seconds``)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = timed(VecMonitor(FlapMavVecEnv(cfg["env_id"], cfg["num_envs"], **cfg["env"])))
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


def versions(row: Learner | None = None) -> dict[str, str]:
    """The versions a run used (the learner's library too)."""
    import importlib.metadata

    import gymnasium
    import stable_baselines3
    import torch

    found = {
        "python": platform.python_version(),
        "flapmav": __version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }
    if row is not None and row.module == "sbx":
        found |= {p: importlib.metadata.version(p) for p in ("sbx-rl", "jax", "flax")}
    return found


def hardware() -> str:
    return f"{cpu_model()}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}"


# A replay buffer's arrays (SB3's ReplayBuffer, which SBX uses too), saved as plain arrays.
_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_buffer(model: Any, path: Path) -> None:
    """The replay buffer's arrays and position, to ``path`` (.npz), written under another
    name and renamed into place."""
    buf = model.replay_buffer
    arrays = {k: getattr(buf, k) for k in _BUFFER_ARRAYS if getattr(buf, k, None) is not None}
    partial = path.with_name("partial_" + path.name)
    with partial.open("wb") as fh:
        np.savez(fh, pos=np.array(buf.pos), full=np.array(buf.full), **arrays)
    os.replace(partial, path)


def load_buffer(model: Any, path: Path) -> None:
    """The replay buffer saved by :func:`save_buffer` into ``model``'s, checked array by array."""
    buf = model.replay_buffer
    try:
        with np.load(path, allow_pickle=False) as saved:
            for k in _BUFFER_ARRAYS:
                if getattr(buf, k, None) is None:
                    continue
                if k not in saved or saved[k].shape != getattr(buf, k).shape:
                    got = saved[k].shape if k in saved else "none"
                    raise ValueError(f"{path}: its {k} has shape {got}, the learner's buffer {getattr(buf, k).shape}")
                getattr(buf, k)[...] = saved[k]
            buf.pos, buf.full = int(saved["pos"]), bool(saved["full"])
    except (OSError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path}: not a readable replay buffer ({e}); truncated or corrupted?") from None


def eval_config(cfg: dict[str, Any]) -> dict[str, Any]:
    """The config's ``[eval]`` over the defaults (a config saved before ``[eval]`` has none)."""
    return {**TRAIN_DEFAULTS["eval"], **cfg.get("eval", {})}


def evaluator_of(cfg: dict[str, Any], out: Path, resumed_at: int | None) -> Evaluator | None:
    """The evaluations of a run of ``cfg`` into ``out``, if it has any (``eval.every_steps``):
    MIM's level flown now, and, resuming at ``resumed_at`` steps, the curve of
    ``evaluations.csv`` up to them (the rows after the checkpoint are flown again)."""
    ev_cfg = eval_config(cfg)
    if ev_cfg["every_steps"] <= 0:
        return None
    task = eval_task(cfg["env_id"], ev_cfg["task"])
    evaluator = Evaluator(mim_level(task, ev_cfg["seeds"]), policy_env(cfg["env"]))
    if resumed_at is not None and (out / "evaluations.csv").exists():
        with (out / "evaluations.csv").open() as fh:
            for r in csv.DictReader(fh):
                if int(r["steps"]) <= resumed_at:
                    typed = {k: (r[k] == "True") if k == "reached" else float(r[k]) for k in CURVE_COLUMNS}
                    evaluator.rows.append(typed | {"steps": int(r["steps"])})
    return evaluator


def postfix(row: dict[str, Any], evaluator: Evaluator) -> str:
    """The progress bar's note of the latest evaluation ``row``, beside MIM's level."""
    return (
        f"eval {row['rms_error_m'] * 100:.2f} cm (MIM {row['mim_rms_error_m'] * 100:.2f}), "
        f"{row['energy_J']:.4f} J (MIM {row['mim_energy_J']:.4f}){', reached' if evaluator.reached else ''}"
    )


def time_to_mim(evaluator: Evaluator) -> dict[str, Any]:
    """``train_meta.json``'s ``time_to_mim``: MIM's level and the first evaluation that reached it."""
    first = evaluator.reached
    return {
        "task": evaluator.level.task,
        "seeds": list(evaluator.level.seeds),
        "mim_rms_error_m": evaluator.level.rms_error_m,
        "mim_energy_J": evaluator.level.energy_J,
        "reached": first is not None,
        "wall_s": first["wall_s"] if first else None,
        "steps": first["steps"] if first else None,
    }


def one_thread() -> None:
    """The learner's arithmetic on one thread (see the module docs): torch's, and JAX's if
    it has not been imported yet (XLA reads its flags once)."""
    import sys

    import torch

    torch.set_num_threads(1)
    if "jax" not in sys.modules:
        flags = os.environ.get("XLA_FLAGS", "")
        os.environ["XLA_FLAGS"] = f"{flags} --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1".strip()


def _build(row: Learner, cfg: dict[str, Any], seed: int, env: Any) -> Any:
    cls = row.load()
    kwargs = dict(cfg[row.section])
    if row.off_policy and "action_noise" in kwargs:  # TD3's exploration: a standard deviation in action units
        from stable_baselines3.common.noise import NormalActionNoise

        sigma = float(kwargs.pop("action_noise"))
        shape = env.action_space.shape
        kwargs["action_noise"] = NormalActionNoise(np.zeros(shape), sigma * np.ones(shape))
    try:
        model = cls("MlpPolicy", env, seed=seed, verbose=0, **kwargs)
    except TypeError as e:
        raise ValueError(f"[{row.section}]: {e}") from None
    if cfg["env"].get("residual") is not None:
        zero_output(model, row)
    return model


def zero_output(model: Any, row: Learner) -> None:
    """Sets the policy's output layer (its action's mean, and a target actor's) to zero,
    weights and bias: a fresh residual policy's deterministic action is then 0, and the
    residual environment (``residual = "mim"`` or ``"scfm"``) flies its baseline exactly.
    SB3's PPO, SAC and TD3; any other learner is refused, by name."""
    import torch

    policy = model.policy
    if row.name == "ppo":
        layers = [policy.action_net]
    elif row.name in ("sac", "td3"):
        actors = [policy.actor] + ([policy.actor_target] if hasattr(policy, "actor_target") else [])
        # SAC's mu is a Linear; TD3's is a Sequential that ends in Linear, Tanh.
        layers = [[m for m in a.mu.modules() if isinstance(m, torch.nn.Linear)][-1] for a in actors]
    else:
        raise ValueError(
            f"algo = {row.name!r} cannot start a residual policy at zero (its output layer is not torch's); "
            "use one of 'ppo', 'sac', 'td3'"
        )
    with torch.no_grad():
        for layer in layers:
            layer.weight.zero_()
            layer.bias.zero_()


def hold_policy(model: Any, held: bool) -> None:
    """Holds (``held``) or frees a residual PPO policy: its mean's output layer and its log
    standard deviation stop (or resume) learning. The output layer starts at zero
    (:func:`zero_output`), so no gradient reaches the actor's hidden layers through it
    either: the action's distribution stays where it starts, and only the value function
    learns."""
    policy = model.policy
    for p in (*policy.action_net.parameters(), policy.log_std):
        p.requires_grad_(not held)


def _load(row: Learner, cfg: dict[str, Any], seed: int, env: Any, model_path: Path) -> Any:
    if row.name == "ppo":
        return load_ppo(
            model_path, env=env, seed=seed, observation_space=env.observation_space, action_space=env.action_space
        )
    try:
        return row.load().load(str(model_path), env=env, seed=seed)
    except Exception as e:  # the libraries' own errors, of many types, for a damaged file
        raise ValueError(f"{model_path}: cannot load this {row.name} model ({type(e).__name__}: {e})") from None


def train(
    cfg: dict[str, Any],
    seed: int,
    out: Path,
    resume: bool = False,
    progress: bool = True,
    on_checkpoint: Callable[[int, list[dict[str, str]]], None] | None = None,
) -> dict[str, Any]:
    """Trains (or continues, with ``resume``) a run of ``cfg`` into ``out``; returns its
    ``train_meta.json``. ``on_checkpoint(steps, rows)`` is called after each checkpoint is
    written, with the rows of the learning curve so far (a Tune trial reports it:
    training/tune_sweep.py)."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed
    from tqdm import tqdm

    row = learner(cfg["algo"])
    if row.name == "rllib-ppo":
        raise ValueError(
            "algo = 'rllib-ppo' trains with flapmav_env.learn.rllib.train (RLlib has an interface of its own)"
        )
    warmup = cfg.get("critic_warmup_steps", 0)
    if warmup and row.name != "ppo":
        raise ValueError(f"critic_warmup_steps = {warmup} needs algo = 'ppo' (it holds PPO's policy), not {row.name!r}")
    if warmup and cfg["env"].get("residual") is None:
        raise ValueError(
            f"critic_warmup_steps = {warmup} holds a residual policy at its baseline; set env.residual "
            "(a policy that does not start at zero would still move through its hidden layers)"
        )
    one_thread()
    out.mkdir(parents=True, exist_ok=True)
    set_random_seed(seed)
    start = latest_checkpoint(out) if resume else None
    if start is None:
        env = make_env(cfg, seed)
        model = _build(row, cfg, seed, env)
        done = 0
    else:
        model_path, stats_path = start
        try:
            env = make_env(cfg, seed, stats_path)
            model = _load(row, cfg, seed, env, model_path)
            if row.off_policy:
                buffer = model_path.with_name(model_path.name.replace("model_", "replay_").replace(".zip", ".npz"))
                load_buffer(model, buffer)
        except ValueError as e:
            raise ValueError(f"cannot resume: {e}") from None
        done = model.num_timesteps
        print(f"resuming from {model_path} at {done} steps")
    if warmup:
        hold_policy(model, done < warmup)
    # SB3's CSV log starts a new file; a resumed run keeps the rows up to its checkpoint.
    before = progress_rows(out / "progress.csv", done) if start is not None else []
    model.set_logger(configure(str(out), ["csv", "tensorboard"]))
    previous = json.loads((out / "train_meta.json").read_text()) if start and (out / "train_meta.json").exists() else {}

    ev_cfg = eval_config(cfg)
    evaluator = evaluator_of(cfg, out, done if start is not None else None)

    def act_of() -> Callable[[np.ndarray], np.ndarray]:
        norm = env  # VecNormalize: the statistics as they are now
        return lambda obs: model.predict(norm.normalize_obs(obs), deterministic=True)[0]

    t0 = time.time()
    every = max(1, cfg["checkpoint_every"] // cfg["num_envs"])

    class Progress(BaseCallback):
        """The bar, the evaluations and the checkpoints."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(
                total=cfg["total_timesteps"], initial=done, unit="step", desc=cfg["env_id"], disable=not progress
            )
            self.next_eval = (done // ev_cfg["every_steps"] + 1) * ev_cfg["every_steps"] if evaluator else None
            self.stop = False
            self.fresh = False

        def _evaluate(self) -> None:
            assert evaluator is not None
            r = evaluator(self.model.num_timesteps, act_of)
            write_csv(out / "evaluations.csv", evaluator.rows, CURVE_COLUMNS)
            self.bar.set_postfix_str(postfix(r, evaluator))
            self.stop = bool(ev_cfg["stop_at_mim"] and r["reached"])

        def _on_rollout_start(self) -> None:
            self.fresh = True
            if warmup:  # the rollout just collected is the first that the policy learns from
                hold_policy(self.model, self.model.num_timesteps < warmup)

        def _on_step(self) -> bool:
            steps = self.model.num_timesteps
            self.bar.update(steps - self.bar.n)
            if self.n_calls % every == 0:
                folder = out / "checkpoints"
                folder.mkdir(exist_ok=True)
                save_stats(env, folder / f"model_vecnormalize_{steps}_steps.json")
                if row.off_policy:
                    save_buffer(self.model, folder / f"replay_{steps}_steps.npz")
                self.model.save(str(folder / "partial_model.zip"))
                os.replace(folder / "partial_model.zip", folder / f"model_{steps}_steps.zip")
                if on_checkpoint is not None:
                    on_checkpoint(steps, before + progress_rows(out / "progress.csv", None))
            # An evaluation is due: flown at the first step of a rollout, after the learner's
            # last update, so that a run stopped there saves the policy and the
            # normalisation that were evaluated.
            # (The last step's is left to the end, after the last update.)
            due = self.next_eval is not None and self.next_eval <= steps < cfg["total_timesteps"]
            if self.fresh and due:
                self.next_eval = (steps // ev_cfg["every_steps"] + 1) * ev_cfg["every_steps"]
                self._evaluate()
            self.fresh = False
            if cfg.get("max_wall_s", 0) and time.time() - PROCESS_START >= cfg["max_wall_s"]:
                self.stop = True
            return not self.stop

        def _on_training_end(self) -> None:
            if (
                evaluator is not None
                and not self.stop
                and (not evaluator.rows or evaluator.rows[-1]["steps"] < self.model.num_timesteps)
            ):
                self._evaluate()
            self.bar.close()

    remaining = max(0, cfg["total_timesteps"] - done)
    model.learn(remaining, callback=CallbackList([Progress()]), reset_num_timesteps=start is None)
    learn_s = time.time() - t0
    wall = learn_s + previous.get("wall_time_s", 0.0)
    model.save(str(out / "model.zip"))
    save_stats(env, out / "vecnormalize.json")
    if before:
        model.logger.close()
        write_progress(out / "progress.csv", before + progress_rows(out / "progress.csv", None))
    meta: dict[str, Any] = {
        "env_id": cfg["env_id"],
        "algo": row.name,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": wall,
        "process_s": time.time() - PROCESS_START,
        # This process's: its training time (learn), and in it the environments' and the
        # evaluations' (the learner's is the rest).
        "learn_s": learn_s,
        "env_s": float(env.venv.seconds),
        "eval_s": evaluator.eval_s if evaluator is not None else 0.0,
        "hardware": hardware(),
        "versions": versions(row),
        "config": cfg,
    }
    if evaluator is not None:
        meta["time_to_mim"] = time_to_mim(evaluator)
    (out / "train_meta.json").write_text(json.dumps(meta, indent=2))
    env.close()
    return meta
