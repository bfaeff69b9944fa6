"""The files of a saved PPO run (stable-baselines3), read and written without pickles.

A run of ``training/train_ppo.py`` saves three things: the model (``model.zip``), the
observation and reward normalisation of its ``VecNormalize`` (``vecnormalize.json``) and
its metadata (``train_meta.json``); checkpoints save the first two beside each other.

- **Normalisation statistics** are JSON (:func:`save_stats`, :func:`read_stats`): the
  running means, variances and counts, written with every float's shortest exact
  representation, so that they read back bit for bit, and the settings
  (``clip_obs``, ``gamma``, ...). SB3 itself pickles the whole ``VecNormalize``; a data
  file that can run code when it is opened is not needed for a few arrays.
- **The model** is SB3's zip, which stores its weights as torch tensors (read with
  ``weights_only=True`` by SB3) and some Python objects pickled (the policy class, the
  spaces, the schedules, the last observations). :func:`load_ppo` reads it without
  unpickling any of them: it checks the zip's plain entries against the environment and
  passes SB3 the objects built here instead (``custom_objects``). A model whose pickled
  entries it does not know is refused, never unpickled. Even so, a model file is code's
  input: load only policies you trust.
- Every bad file (missing, truncated, corrupted, or saved for another environment) is a
  ``ValueError`` that names the file.

Runs trained before the statistics were JSON have ``vecnormalize.pkl``; convert such a run
you trust with ``python training/convert_vecnormalize.py RUN_FOLDER``.

Requires the ``train`` extra.
"""

from __future__ import annotations

import json
import math
import os
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["STATS_FORMAT", "Stats", "load_ppo", "normalizer", "read_stats", "save_stats", "stats_of"]

#: The ``format`` entry of a statistics file; a change of layout changes it.
STATS_FORMAT = "flapmav-vecnormalize-1"

# VecNormalize's settings that a statistics file keeps, with their types.
_SETTINGS = {
    "norm_obs": bool,
    "norm_reward": bool,
    "clip_obs": float,
    "clip_reward": float,
    "gamma": float,
    "epsilon": float,
}


@dataclass(frozen=True)
class Stats:
    """What a ``VecNormalize`` knows: the running mean, variance and count of the
    observations and of the discounted returns, and its settings."""

    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float
    ret_mean: float
    ret_var: float
    ret_count: float
    norm_obs: bool
    norm_reward: bool
    clip_obs: float
    clip_reward: float
    gamma: float
    epsilon: float

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """``VecNormalize.normalize_obs`` (not training), the same operations in the same
        order, so the same bits."""
        if not self.norm_obs:
            return np.array(obs, copy=True)
        return np.clip(
            (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs
        ).astype(np.float32)


def stats_of(norm: Any) -> Stats:
    """The statistics of a ``VecNormalize``."""
    return Stats(
        obs_mean=np.array(norm.obs_rms.mean, dtype=np.float64),
        obs_var=np.array(norm.obs_rms.var, dtype=np.float64),
        obs_count=float(norm.obs_rms.count),
        ret_mean=float(norm.ret_rms.mean),
        ret_var=float(norm.ret_rms.var),
        ret_count=float(norm.ret_rms.count),
        norm_obs=bool(norm.norm_obs),
        norm_reward=bool(norm.norm_reward),
        clip_obs=float(norm.clip_obs),
        clip_reward=float(norm.clip_reward),
        gamma=float(norm.gamma),
        epsilon=float(norm.epsilon),
    )


def save_stats(norm: Any, path: Path) -> None:
    """Writes the statistics of the ``VecNormalize`` ``norm`` to ``path`` as JSON, atomically
    (a reader never sees half a file)."""
    s = stats_of(norm)
    doc = {
        "format": STATS_FORMAT,
        "obs": {"mean": s.obs_mean.tolist(), "var": s.obs_var.tolist(), "count": s.obs_count},
        "ret": {"mean": s.ret_mean, "var": s.ret_var, "count": s.ret_count},
        **{k: getattr(s, k) for k in _SETTINGS},
    }
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    os.replace(tmp, path)


def read_stats(path: Path) -> Stats:
    """The statistics in ``path`` (written by :func:`save_stats`), or a ``ValueError`` that
    names the file and what is wrong with it."""
    path = Path(path)
    try:
        doc = json.loads(path.read_bytes())
    except FileNotFoundError:
        raise ValueError(f"{path}: no such normalisation statistics file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(
            f"{path}: not a normalisation statistics file (not valid JSON: {e}); truncated or corrupted?"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != STATS_FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{path}: format = {found!r}, expected {STATS_FORMAT!r}")

    def number(where: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{path}: {where} = {value!r} must be a finite number")
        return float(value)

    def vector(where: str, value: Any) -> np.ndarray:
        if not isinstance(value, list) or not value:
            raise ValueError(f"{path}: {where} must be a non-empty list of numbers")
        return np.array([number(f"{where}[{i}]", v) for i, v in enumerate(value)], dtype=np.float64)

    try:
        obs, ret = doc["obs"], doc["ret"]
        settings = {k: doc[k] for k in _SETTINGS}
        mean, var = vector("obs.mean", obs["mean"]), vector("obs.var", obs["var"])
        fields = dict(
            obs_count=number("obs.count", obs["count"]),
            ret_mean=number("ret.mean", ret["mean"]),
            ret_var=number("ret.var", ret["var"]),
            ret_count=number("ret.count", ret["count"]),
        )
    except (KeyError, TypeError) as e:
        raise ValueError(f"{path}: missing or misplaced entry {e} in the normalisation statistics") from None
    if mean.shape != var.shape:
        raise ValueError(f"{path}: obs.mean has {mean.size} entries and obs.var {var.size}; they must match")
    if np.any(var < 0) or fields["ret_var"] < 0:
        raise ValueError(f"{path}: a variance is negative")
    for k, t in _SETTINGS.items():
        v = settings[k]
        ok = (
            isinstance(v, bool)
            if t is bool
            else (not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v))
        )
        if not ok:
            raise ValueError(f"{path}: {k} = {v!r} must be a {'boolean' if t is bool else 'finite number'}")
    return Stats(
        obs_mean=mean,
        obs_var=var,
        obs_count=fields["obs_count"],
        ret_mean=fields["ret_mean"],
        ret_var=fields["ret_var"],
        ret_count=fields["ret_count"],
        norm_obs=bool(settings["norm_obs"]),
        norm_reward=bool(settings["norm_reward"]),
        clip_obs=float(settings["clip_obs"]),
        clip_reward=float(settings["clip_reward"]),
        gamma=float(settings["gamma"]),
        epsilon=float(settings["epsilon"]),
    )


def _check_obs_dim(path: Path, stats: Stats, space: gym.Space[Any]) -> None:
    shape = getattr(space, "shape", None)
    if shape != stats.obs_mean.shape:
        raise ValueError(
            f"{path}: statistics of observations of shape {stats.obs_mean.shape}, but the environment's are {shape}"
        )


def normalizer(path: Path, venv: Any, *, training: bool = True) -> Any:
    """A ``VecNormalize`` around ``venv`` holding the statistics in ``path``: how a resumed
    run continues its normalisation. A file for other observations is refused by name."""
    from stable_baselines3.common.vec_env import VecNormalize

    stats = read_stats(path)
    _check_obs_dim(Path(path), stats, venv.observation_space)
    norm = VecNormalize(venv, training=training, **{k: getattr(stats, k) for k in _SETTINGS})
    obs_rms: Any = norm.obs_rms  # a RunningMeanStd: the observations are a Box
    obs_rms.mean, obs_rms.var, obs_rms.count = stats.obs_mean.copy(), stats.obs_var.copy(), stats.obs_count
    norm.ret_rms.mean, norm.ret_rms.var, norm.ret_rms.count = (
        np.array(stats.ret_mean),
        np.array(stats.ret_var),
        stats.ret_count,
    )
    return norm


# The pickled entries of a PPO zip that flapmav's runs have, and what stands in for each.
_CONSTANT = re.compile(r"ConstantSchedule\(val=([-+0-9.eE]+)\)")


def _stand_ins(
    path: Path, data: dict[str, Any], observation_space: gym.Space[Any], action_space: gym.Space[Any]
) -> dict[str, Any]:
    from stable_baselines3.common.policies import ActorCriticPolicy

    def constant(key: str) -> float:
        m = _CONSTANT.fullmatch(str(data[key].get("value_schedule", "")))
        if m is None:
            raise ValueError(f"{path}: {key} is not a constant schedule; flapmav loads only the models it trains")
        return float(m.group(1))

    def space_shape(key: str) -> tuple[int, ...]:
        shape = data.get(key, {}).get("_shape") if isinstance(data.get(key), dict) else None
        if not isinstance(shape, list) or not all(isinstance(n, int) and not isinstance(n, bool) for n in shape):
            raise ValueError(f"{path}: its {key} has no readable shape")
        return tuple(shape)

    for key, space in (("observation_space", observation_space), ("action_space", action_space)):
        if space_shape(key) != space.shape:
            raise ValueError(
                f"{path}: a model of {key} shape {space_shape(key)}, but the environment's is {space.shape}"
            )
    if data["policy_class"].get("__module__") != "stable_baselines3.common.policies":
        raise ValueError(f"{path}: its policy class is not SB3's actor-critic policy")
    known = {
        "policy_class": ActorCriticPolicy,
        "observation_space": observation_space,
        "action_space": action_space,
        "clip_range": None,  # filled below
        "lr_schedule": None,  # rebuilt from the plain learning_rate by SB3
        "rollout_buffer_class": None,  # SB3's RolloutBuffer, its choice for Box spaces
        "_last_obs": None,  # the environment is reset on loading
        "_last_episode_starts": None,
        "_last_original_obs": None,
        "ep_info_buffer": None,  # the logs' smoothing window starts again
        "ep_success_buffer": None,
    }
    pickled = {k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v}
    unknown = sorted(pickled - set(known))
    if unknown:
        raise ValueError(f"{path}: pickled entries {unknown} that flapmav does not rebuild; it does not unpickle them")
    known["clip_range"] = constant("clip_range")
    return {k: known[k] for k in pickled}


def load_ppo(
    path: Path, env: Any = None, *, observation_space: gym.Space[Any], action_space: gym.Space[Any], **kwargs: Any
) -> Any:
    """``PPO.load(path, env, **kwargs)`` without unpickling anything: the model's pickled
    entries are replaced by objects built from the spaces (see the module docs), after its
    plain entries are checked against them. A missing, truncated or corrupted zip, or one
    saved for other spaces, is a ``ValueError`` naming the file."""
    from stable_baselines3 import PPO

    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
            if z.testzip() is not None:
                raise zipfile.BadZipFile("a member's checksum does not match")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such model file") from None
    except (zipfile.BadZipFile, KeyError, EOFError, OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable SB3 model zip ({e}); truncated or corrupted?") from None
    if not isinstance(data, dict) or "policy_class" not in data:
        raise ValueError(f"{path}: not an SB3 model (its data has no policy_class)")
    custom = _stand_ins(path, data, observation_space, action_space)
    try:
        return PPO.load(str(path), env=env, custom_objects=custom, **kwargs)
    except RuntimeError as e:  # torch: the weights do not fit the policy built for these spaces
        raise ValueError(f"{path}: its weights do not load: {str(e).splitlines()[0]}") from None
