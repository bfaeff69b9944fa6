"""The configs: the model's :class:`Params`, an environment's :class:`EnvConfig` and a
flight's :class:`FlightConfig` (gains and limits), all defined in the Rust core with their
defaults, units and ranges, and the docs tables made from their field tables. (The
training configs are :mod:`flapmav_env.learn.config`'s.)

Python repeats none of it: ``Params.fields()`` and ``EnvConfig.fields()`` are the core's
tables.
"""

from __future__ import annotations

import textwrap
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .._core import DEPRECATED_ENV_NAMES, EnvConfig, FlightConfig, Params
from .checks import short

__all__ = [
    "EnvConfig",
    "FlightConfig",
    "Params",
    "default_env_config",
    "default_flight_config",
    "env_config",
    "flight_config",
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
    :func:`default_flight_config`, a :class:`FlightConfig`, or None (the default). A file or
    a dict may be partial: what it sets, over the shipped config (e.g. ``{"steer":
    {"mim_roll_dk": 5.0}}`` in a training config's ``[env.gains.steer]``)."""
    if gains is None or isinstance(gains, FlightConfig):
        return gains
    if isinstance(gains, Mapping):
        _check_flight_types(gains)
        merged = FlightConfig().to_dict()
        for section, entries in gains.items():
            merged[section].update(entries)
        return FlightConfig(**merged)
    if not isinstance(gains, (str, Path)):
        raise TypeError(
            f"gains = {short(gains)} must be a flight config file, a dict of its sections, a FlightConfig or None"
        )
    if not str(gains).strip():
        raise ValueError(f"gains = {str(gains)!r} is not a file name (a flight config .toml)")
    try:
        return FlightConfig.from_file(Path(gains))
    except ValueError as e:  # the core's TOML errors span two lines
        raise ValueError(f"gains = {str(gains)!r}: {' '.join(str(e).split())}") from None


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


_FLIGHT_DEFAULTS: dict[str, Any] = {}


def _check_flight_types(gains: Mapping[str, Any]) -> None:
    """The sections, keys and types of a flight config given as a dict, checked against the
    shipped one's so that an error names the setting (the core's type errors do not)."""
    if not _FLIGHT_DEFAULTS:
        _FLIGHT_DEFAULTS.update(FlightConfig().to_dict())
    for section, entries in gains.items():
        if section not in _FLIGHT_DEFAULTS:
            raise ValueError(
                f"flight config: unknown section {short(section)}; the sections are {', '.join(_FLIGHT_DEFAULTS)}"
            )
        if not isinstance(entries, Mapping):
            raise TypeError(
                f"flight config: {section} = {short(entries)} must be a table of {', '.join(_FLIGHT_DEFAULTS[section])}"
            )
        for key, value in entries.items():
            if key not in _FLIGHT_DEFAULTS[section]:
                raise ValueError(
                    f"flight config: unknown key {section}.{short(key)}; the keys are {', '.join(_FLIGHT_DEFAULTS[section])}"
                )
            default = _FLIGHT_DEFAULTS[section][key]
            if isinstance(default, list):
                if not (
                    isinstance(value, (list, tuple)) and len(value) == len(default) and all(map(_is_number, value))
                ):
                    raise TypeError(
                        f"flight config: {section}.{key} = {short(value)} must be a list of {len(default)} numbers"
                    )
            elif not _is_number(value):
                raise TypeError(f"flight config: {section}.{key} = {short(value)} must be a number")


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
