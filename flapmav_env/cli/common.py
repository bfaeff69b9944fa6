"""What the subcommands of ``flapmav`` share: the user-error type, loading a parameter file,
the ``--policy`` argument, and printing a result as aligned lines or one JSON object."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from .. import _core


class CliError(Exception):
    """A user error: reported as one line on stderr, exit status 2."""


def load_params(path: Path | None) -> _core.Params:
    """The parameters of ``--config FILE``, or the defaults."""
    return _core.Params() if path is None else _core.Params.from_file(path)


def add_policy_argument(parser: argparse.ArgumentParser, help: str) -> None:
    """``--policy DIR``, repeatable, into ``args.policy`` (a list of paths): the saved
    policies a command reads, ``help`` saying which of a folder's policies it takes."""
    parser.add_argument("--policy", type=Path, action="append", default=[], metavar="DIR", help=help)


def rad(deg: float | None) -> float | None:
    """Degrees to radians, None kept."""
    return None if deg is None else math.radians(deg)


def print_result(obj: dict[str, Any], as_json: bool) -> None:
    """One JSON object, or one ``key  value`` line per entry (floats to 6 digits)."""
    if as_json:
        print(json.dumps(obj))
        return
    width = max(map(len, obj))
    for key, value in obj.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")
