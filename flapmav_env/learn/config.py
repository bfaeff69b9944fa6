"""Training configs (``training/configs/*.toml``): what ``flapmav train``, the training
scripts of ``training/`` and the training benchmarks read.

A config names the environment (``env_id``) and the learner (``algo``, a row of
:data:`flapmav_env.learn.learners.LEARNERS`; PPO where it says nothing), the steps and
environments, a limit on the wall time (``max_wall_s`` seconds from the process's
start, 0 for none: training stops there, and saves), a warm-up of the critic
(``critic_warmup_steps``, for a residual policy: for so many steps PPO trains only its
value function, the policy held at its baseline), and tables of keyword arguments: ``[env]`` for the environment, one table
per learner (``[ppo]``, ``[sac]``, ``[td3]``, ``[sbx-sac]`` ...; the learner in use reads
its own), ``[normalize]`` for SB3's ``VecNormalize``, and ``[eval]`` for the evaluations
during training that time-to-MIM is read from (:mod:`flapmav_env.learn.evaluation`):

=================  =======  ==========================================================================
key of ``[eval]``  default  meaning
=================  =======  ==========================================================================
every_steps        0        environment steps between evaluations (0: none during training)
seeds              EVAL     the evaluation's episode seeds (those of ``flapmav evaluate``)
task               ""       the maneuver flown ("": the training task, or Hover for RandomWaypoints)
stop_at_mim        false    stop training at the first evaluation that reaches MIM's level
=================  =======  ==========================================================================
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..envs.checks import short
from ..study.evaluation import EVAL_SEEDS
from .learners import LEARNERS

__all__ = ["TRAIN_DEFAULTS", "TRAIN_KEYS", "train_config"]

#: What a training config holds where it says nothing.
TRAIN_DEFAULTS: dict[str, Any] = {
    "algo": "ppo",
    "total_timesteps": 1_000_000,
    "num_envs": 16,
    "checkpoint_every": 100_000,
    "max_wall_s": 0,
    "critic_warmup_steps": 0,
    "env": {},
    **{section: {} for section in dict.fromkeys(row.section for row in LEARNERS.values())},
    "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
    "eval": {"every_steps": 0, "seeds": list(EVAL_SEEDS), "task": "", "stop_at_mim": False},
}

#: The keys of a training config.
TRAIN_KEYS: tuple[str, ...] = ("env_id", *TRAIN_DEFAULTS)


def train_config(path: str | Path, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """A training config: the TOML file over :data:`TRAIN_DEFAULTS`, then
    ``section.key=value`` overrides (TOML values). It must name ``env_id``. Every error is a
    ValueError that names the file (or the override), the key and its value."""
    path = Path(path)
    cfg: dict[str, Any] = json.loads(json.dumps(TRAIN_DEFAULTS))
    try:
        loaded = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:  # both ValueErrors; say which file
        raise ValueError(f"{path}: {' '.join(str(e).split())}") from None
    for key, value in loaded.items():
        _check_key(key, str(path))
        if isinstance(value, dict) and isinstance(cfg.get(key), dict):
            cfg[key].update(value)
        else:
            cfg[key] = value
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value, e.g. ppo.learning_rate=1e-4")
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"--set {item!r}: the value is not a TOML value ({' '.join(str(e).split())})") from None
        *sections, leaf = key.split(".")
        if not all((*sections, leaf)):
            raise ValueError(f"--set {item!r}: the key {key!r} has an empty part; expected e.g. ppo.learning_rate=1e-4")
        _check_key(sections[0] if sections else leaf, f"--set {item!r}")
        node = cfg
        for depth, section in enumerate(sections):
            node = node.setdefault(section, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {item!r}: {'.'.join(sections[: depth + 1])} is {short(node)}, not a table")
        node[leaf] = value
    if "env_id" not in cfg:
        raise ValueError(f'{path}: the config must name env_id (e.g. env_id = "FlapMAV-Hover-v4")')
    for key, value in cfg.items():
        if isinstance(TRAIN_DEFAULTS.get(key), dict):
            if not isinstance(value, dict):
                raise ValueError(f"{path}: {key} = {short(value)} must be a table ([{key}])")
        elif key in ("env_id", "algo"):
            if not isinstance(value, str):
                raise ValueError(f"{path}: {key} = {short(value)} must be a string")
        else:
            low = 0 if key in ("total_timesteps", "max_wall_s", "critic_warmup_steps") else 1
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"{path}: {key} = {short(value)} is outside the allowed range: whole numbers >= {low}")
    if cfg["algo"] not in LEARNERS:
        raise ValueError(f"{path}: algo = {short(cfg['algo'])} is not one of {', '.join(LEARNERS)}")
    _check_eval(cfg["eval"], str(path))
    return cfg


def _check_key(key: str, where: str) -> None:
    if key not in TRAIN_KEYS:
        raise ValueError(f"{where}: unknown key {key!r}; a training config's keys are {', '.join(TRAIN_KEYS)}")


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_eval(ev: dict[str, Any], where: str) -> None:
    for key in ev:
        if key not in TRAIN_DEFAULTS["eval"]:
            raise ValueError(
                f"{where}: unknown key eval.{key}; the keys of [eval] are {', '.join(TRAIN_DEFAULTS['eval'])}"
            )
    if not _whole(ev["every_steps"]) or ev["every_steps"] < 0:
        raise ValueError(
            f"{where}: eval.every_steps = {short(ev['every_steps'])} is outside the allowed range: whole numbers >= 0"
        )
    seeds = ev["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(_whole(s) and 0 <= s < 2**63 for s in seeds):
        raise ValueError(f"{where}: eval.seeds = {short(seeds)} must be a non-empty list of whole numbers in [0, 2^63)")
    if not isinstance(ev["task"], str):
        raise ValueError(
            f'{where}: eval.task = {short(ev["task"])} must be a task\'s name, or "" for the training task'
        )
    if not isinstance(ev["stop_at_mim"], bool):
        raise ValueError(f"{where}: eval.stop_at_mim = {short(ev['stop_at_mim'])} must be true or false")
