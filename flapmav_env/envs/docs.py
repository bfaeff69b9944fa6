"""The tables of the environments' docs (:mod:`flapmav_env.envs`), made from the core's
layouts and field tables; a test holds the package docstring to them."""

from __future__ import annotations

import math
import textwrap

from .. import _core
from .config import EnvConfig, rst_table


def observation_table() -> str:
    """The observation layout as a table: index, name, meaning and unit."""
    rows = []
    for f in _core.OBS_FIELDS:
        first, last = f["start"], f["start"] + f["len"] - 1
        rows.append((f"{first}" if first == last else f"{first}-{last}", f["name"], f["doc"], f["unit"]))
    return rst_table(("index", "name", "meaning", "unit"), rows)


def arguments_table() -> str:
    """The environment arguments as a table: name, default, unit, allowed range and meaning."""
    rows = []
    for f in EnvConfig.fields():
        default, unit = f["default"], f["unit"]
        if isinstance(default, str):
            shown = repr(default)
        elif isinstance(default, float) and unit == "rad":
            shown = f"{default:.6g} ({math.degrees(default):.6g} deg)"
        else:
            shown = str(default)
        rows.append((f["name"], shown, unit, f"{f['doc']} Allowed: {f['range']}."))
    return rst_table(("argument", "default", "unit", "meaning"), rows, wrap=60)


def action_table(actuation: str) -> str:
    """The action layout of ``actuation`` as a table: index, name, meaning, unit, and the
    commands that -1, 0 (hover) and +1 give on the default vehicle and flight config."""

    def show(x: float, unit: str) -> str:
        return f"{x:.6g} ({math.degrees(x):.6g} deg)" if unit == "rad" else f"{x:.6g}"

    batch = _core.BatchEnv(1, EnvConfig(actuation=actuation), params=None, flight=None, autoreset="disabled")
    rows = [
        (
            str(i),
            f["name"],
            f["doc"],
            f["unit"],
            show(f["low"], f["unit"]),
            show(f["hover"], f["unit"]),
            show(f["high"], f["unit"]),
        )
        for i, f in enumerate(batch.action_fields())
    ]
    return rst_table(("index", "name", "meaning", "unit", "at -1", "at 0", "at +1"), rows)


def reward_table() -> str:
    """The reward as a literal block: the sum of the core's ``REWARD_TERMS``, then each term's
    formula (the one text of it, naming the settings it reads)."""
    terms = _core.REWARD_TERMS
    width = max(len(t["name"]) for t in terms)
    lines = ["    reward = " + " + ".join(t["name"] for t in terms), ""]
    for t in terms:
        lead = f"    {t['name']:<{width}} = "
        lines += textwrap.wrap(
            t["formula"], width=96, initial_indent=lead, subsequent_indent=" " * len(lead), break_on_hyphens=False
        )
    return "\n".join(lines)


def docstring_tables() -> dict[str, str]:
    """The tables of the package docstring, made from the core's layouts and field table."""
    return {
        "observation_table": observation_table(),
        "impedance_table": action_table("impedance"),
        "scfm_table": action_table("scfm"),
        "arguments_table": arguments_table(),
        "reward_table": reward_table(),
    }
