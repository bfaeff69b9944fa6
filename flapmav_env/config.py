"""The configs: the model's :class:`Params`, an environment's :class:`EnvConfig` and a
flight's :class:`FlightConfig` (gains and limits), all defined in the Rust core with their
defaults, units and ranges, and the docs tables made from their field tables; and the
PPO training configs (:func:`ppo_config`), which are the training scripts' own.

Python repeats none of it: ``Params.fields()`` and ``EnvConfig.fields()`` are the core's
tables.
"""

from __future__ import annotations

import json
import textwrap
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ._core import DEPRECATED_ENV_NAMES, EnvConfig, FlightConfig, Params

__all__ = [
    "EnvConfig",
    "FlightConfig",
    "Params",
    "default_env_config",
    "default_flight_config",
    "env_config",
    "flight_config",
    "ppo_config",
    "rst_table",
]

#: Settings renamed when their names took their units: old name -> new name.
RENAMED_ENV_ARGUMENTS: dict[str, str] = dict(DEPRECATED_ENV_NAMES)


def env_config(**settings: Any) -> EnvConfig:
    """An :class:`EnvConfig` from keyword settings. A setting under its old name (see
    :data:`RENAMED_ENV_ARGUMENTS`) still works, with a ``DeprecationWarning``."""
    for old, new in RENAMED_ENV_ARGUMENTS.items():
        if old in settings:
            warnings.warn(f"the environment argument {old!r} is now {new!r}", DeprecationWarning, stacklevel=3)
            if new in settings:
                raise ValueError(f"give {new!r} or its old name {old!r}, not both")
            settings[new] = settings.pop(old)
    return EnvConfig(**settings)


def default_env_config() -> dict[str, Any]:
    """The environment settings and their defaults, from the Rust core."""
    return EnvConfig().to_dict()


def flight_config(gains: str | Path | Mapping[str, Any] | FlightConfig | None) -> FlightConfig | None:
    """A flight config from a TOML file, a dict of sections like
    :func:`default_flight_config`, a :class:`FlightConfig`, or None (the default)."""
    if gains is None or isinstance(gains, FlightConfig):
        return gains
    if isinstance(gains, Mapping):
        return FlightConfig(**gains)
    return FlightConfig.from_file(Path(gains))


def default_flight_config() -> dict[str, Any]:
    """The shipped gains and limits (rust/flapmav-core/config/flight.toml) as a dict."""
    return FlightConfig().to_dict()


def rst_table(header: Sequence[str], rows: Sequence[Sequence[str]], wrap: int | None = None) -> str:
    """A reStructuredText simple table (as Gymnasium's env docstrings show theirs). With
    ``wrap``, the last column is wrapped at that width onto continuation lines, whose other
    cells are blank (as RST reads them)."""
    lines: list[list[str]] = []
    for row in rows:
        last = textwrap.wrap(row[-1], wrap) if wrap else [row[-1]]
        lines.append([*row[:-1], last[0] if last else ""])
        lines += [[""] * (len(row) - 1) + [more] for more in last[1:]]
    widths = [max(len(c) for c in column) for column in zip(header, *lines)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()

    rule = "  ".join("=" * w for w in widths)
    return "\n".join([rule, line(header), rule, *map(line, lines), rule])


#: What a PPO config (``training/configs/*.toml``) holds where it says nothing.
PPO_DEFAULTS: dict[str, Any] = {
    "total_timesteps": 1_000_000,
    "num_envs": 16,
    "checkpoint_every": 100_000,
    "env": {},
    "ppo": {},
    "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
}


def ppo_config(path: str | Path, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """A PPO config: the TOML file over ``PPO_DEFAULTS``, then ``section.key=value``
    overrides (TOML values). It must name ``env_id``. Read by ``training/train_ppo.py`` and
    by the PPO profile of ``flapmav bench-throughput``."""
    path = Path(path)
    cfg: dict[str, Any] = json.loads(json.dumps(PPO_DEFAULTS))
    for key, value in tomllib.loads(path.read_text()).items():
        if isinstance(value, dict):
            cfg.setdefault(key, {}).update(value)
        else:
            cfg[key] = value
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value, e.g. ppo.learning_rate=1e-4")
        key, raw = item.split("=", 1)
        value = tomllib.loads(f"v = {raw}")["v"]
        *sections, leaf = key.split(".")
        node = cfg
        for section in sections:
            node = node.setdefault(section, {})
        node[leaf] = value
    if "env_id" not in cfg:
        raise ValueError(f'{path}: the config must name env_id (e.g. env_id = "FlapMAV-Hover-v4")')
    return cfg
