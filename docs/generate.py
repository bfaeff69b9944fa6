"""The generated pages of the documentation site, written when the site is built
(``conf.py`` calls :func:`write_all`): one page per environment, from the core's task table
and layouts, and the CLI reference, from ``flapmav``'s argument parsers. Nothing here is
typed in: a table the core changes changes its page."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from flapmav_env import _core
from flapmav_env.cli import build_parser
from flapmav_env.envs import docs
from flapmav_env.envs.registry import ENV_VERSION, env_id_of


def _rst(text: str) -> str:
    return "```{eval-rst}\n" + text + "\n```\n"


def task_page(row: dict) -> str:
    """The page of one task: what it flies, its ids, spaces, reward, episode end, arguments
    and version history."""
    name, env_id = row["name"], env_id_of(row["name"])
    if row["random"]:
        flies = "a new reference every episode, drawn from the episode's seed; its length is the drawn path's"
    else:
        flies = (
            f"the built-in maneuver `{row['maneuver']}` (`flapmav fly --maneuver {row['maneuver']}`), "
            f"{row['duration_s']:g} s long by default"
        )
    return f"""# {name}

{row["doc"]}

| | |
|---|---|
| id | `{env_id}` |
| vector id | `gymnasium.make_vec("{env_id}", num_envs=N)` (native: all N vehicles in one Rust call) |
| reference | {flies} |
| observation | `Box(-inf, inf, ({_core.OBS_DIM},), float32)` |
| action | `Box(-1, 1, (5,), float32)` (impedance) or `Box(-1, 1, (4,), float32)` (SCFM) |
| task setting | `task="{name}"` (the server's and the training configs') |

```python
import gymnasium as gym
import flapmav_env  # registers the environments

env = gym.make("{env_id}")
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
```

## Observation

{_rst(docs.observation_table())}
## Action

With `actuation="impedance"` (the default; the stroke stays nominal):

{_rst(docs.action_table("impedance"))}
With `actuation="scfm"` (k_rot = k_op and ψ0 = 0):

{_rst(docs.action_table("scfm"))}
An action outside [-1, 1], or not finite, is an error: nothing is clipped silently.

## Reward

Every term is reported in `info` under its name.

{_rst("::" + chr(10) + chr(10) + docs.reward_table())}
## Episode end

An episode terminates when control is lost (the tilt limit, the flight box around the
reference, a non-finite state, or a tracking error over `max_error_m`), and truncates at the
end of the reference, exactly. The full rules are in
[the environments' reference](../../environments.md#episode-end).

## Arguments

{_rst(docs.arguments_table())}
## Version history

This page is of v{ENV_VERSION}. What changed at each version is in the
[changelog](../../changelog.md#environment-versions).
"""


def _commands(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return list(sub.choices.items())


def cli_page() -> str:
    """Every ``flapmav`` subcommand's ``--help``, as argparse prints it (at 100 columns,
    whatever the terminal)."""
    os.environ["COLUMNS"] = "100"
    parser = build_parser()
    parts = [
        "# Command reference\n",
        "Each command's `--help`, generated from its argument parser when the site is built.\n",
        "```text\n" + parser.format_help() + "```\n",
    ]
    for name, sub in _commands(parser):
        parts += [f"## flapmav {name}\n", "```text\n" + sub.format_help() + "```\n"]
    return "\n".join(parts)


def write_all(out: Path) -> list[Path]:
    """Write the environment pages and the CLI reference into ``out``; their paths."""
    (out / "envs").mkdir(parents=True, exist_ok=True)
    written = []
    for row in _core.TASK_TABLE:
        p = out / "envs" / f"{row['name']}.md"
        p.write_text(task_page(row))
        written.append(p)
    p = out / "cli.md"
    p.write_text(cli_page())
    written.append(p)
    return written
