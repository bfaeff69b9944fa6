"""End-to-end training, timed (``flapmav bench-training``): how long each learner takes, from
the start of its process, to a policy as good as MIM (time-to-MIM,
:mod:`flapmav_env.learn.evaluation`), and where its time goes.

Every run is a ``flapmav train`` process of its own (``--stop-at-mim``, evaluations every
``eval_every`` steps), started here and timed by itself from its own start, so that the
interpreter's start and every import count. A run that has not reached MIM's level when
its step budget is spent, or ``budget_s`` seconds after its start (it stops itself there:
``flapmav train --max-wall-s``), is reported as not reaching it, with its best evaluation.

Rows of ``training.csv`` (one per run): the learner, task and seed; whether and when
(seconds, steps) it reached MIM's level; the steps trained and the wall time; environment
steps per second of training; and the shares of the process's wall time spent starting
(imports, building the environments, flying MIM for its level), in the environments, in
the evaluations and in the learner (the rest). ``curves.csv`` holds every evaluation
(the plot). ``training.md`` is the table per learner, with every seed's figure.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: A run still going this long after its budget (it stops itself at the budget, at its
#: next step) is killed.
KILL_AFTER_S = 120.0
#: The columns of training.csv.
COLUMNS = (
    "learner",
    "task",
    "seed",
    "reached",
    "time_to_mim_s",
    "steps_to_mim",
    "steps",
    "wall_s",
    "steps_per_s",
    "startup_share",
    "env_share",
    "eval_share",
    "learner_share",
    "best_rms_error_m",
    "best_energy_J",
    "mim_rms_error_m",
    "mim_energy_J",
    "stopped",
)
#: The columns of curves.csv.
CURVE_COLUMNS = ("learner", "task", "seed", "steps", "wall_s", "rms_error_m", "energy_J", "reached")


@dataclass(frozen=True)
class Case:
    """One learner on one task, named ``label``: ``flapmav train --config config --algo algo``
    with these overrides, for up to ``timesteps`` steps and ``budget_s`` seconds."""

    label: str
    algo: str
    task: str
    config: Path
    seeds: tuple[int, ...]
    timesteps: int
    budget_s: float
    eval_every: int
    overrides: tuple[str, ...] = ()


#: What a case of a cases file may say, and its default (``None``: it must be given).
CASE_KEYS: dict[str, Any] = {
    "label": None,
    "algo": None,
    "config": None,
    "seeds": [0, 1, 2, 3, 4],
    "timesteps": 2_000_000,
    "budget_s": 120,
    "eval_every": 10_000,
    "overrides": [],
}


def cases_of(path: Path) -> list[Case]:
    """The cases of a cases file (``training/benchmarks/training.toml``): top-level keys
    are the defaults of every ``[[case]]``; a config's path is relative to the file."""
    import tomllib

    from ..learn.config import train_config
    from ..learn.evaluation import eval_task

    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path}: {' '.join(str(e).split())}") from None
    found = []
    defaults = {k: v for k, v in data.items() if k != "case"}
    for key in defaults:
        if key not in CASE_KEYS or CASE_KEYS[key] is None and key != "config":
            raise ValueError(
                f"{path}: unknown top-level key {key!r}; the defaults it may set are {', '.join(k for k, v in CASE_KEYS.items() if v is not None)}"
            )
    for i, raw in enumerate(data.get("case", [])):
        entry = {**CASE_KEYS, **defaults, **raw}
        where = f"{path}: case {i + 1}"
        for key, value in entry.items():
            if key not in CASE_KEYS:
                raise ValueError(f"{where}: unknown key {key!r}; a case's keys are {', '.join(CASE_KEYS)}")
            if value is None:
                raise ValueError(f"{where}: {key} is missing")
        if not entry["seeds"] or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in entry["seeds"]
        ):
            raise ValueError(f"{where}: seeds = {entry['seeds']!r} must be a non-empty list of whole numbers >= 0")
        for key in ("timesteps", "budget_s", "eval_every"):
            if not isinstance(entry[key], int) or isinstance(entry[key], bool) or entry[key] < 1:
                raise ValueError(f"{where}: {key} = {entry[key]!r} is outside the allowed range: whole numbers >= 1")
        config = (path.parent / entry["config"]).resolve()
        cfg = train_config(config, [f'algo="{entry["algo"]}"', *entry["overrides"]])  # every case is a valid config
        found.append(
            Case(
                str(entry["label"]),
                cfg["algo"],
                eval_task(cfg["env_id"], cfg["eval"]["task"]),
                config,
                tuple(entry["seeds"]),
                entry["timesteps"],
                float(entry["budget_s"]),
                entry["eval_every"],
                tuple(entry["overrides"]),
            )
        )
    if not found:
        raise ValueError(f"{path}: no [[case]]")
    labels = [c.label for c in found]
    if len(set(zip(labels, (c.task for c in found)))) != len(found):
        raise ValueError(f"{path}: two cases share a label and a task")
    return found


def run_case(
    case: Case, seed: int, folder: Path, python: str = sys.executable
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Runs ``case`` with ``seed`` in a process of its own, into ``folder``; returns its
    row of training.csv and its curve."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    cmd = [
        python,
        "-m",
        "flapmav_env",
        "train",
        "--config",
        str(case.config),
        "--algo",
        case.algo,
        "--seed",
        str(seed),
        "--out",
        str(folder),
        "--timesteps",
        str(case.timesteps),
        "--eval-every",
        str(case.eval_every),
        "--stop-at-mim",
        "--max-wall-s",
        str(math.ceil(case.budget_s)),
        "--quiet",
        *(a for o in case.overrides for a in ("--set", o)),
    ]
    started = time.time()
    with (folder / "train.log").open("w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            proc.wait(timeout=case.budget_s + KILL_AFTER_S)
            stopped = False
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            stopped = True
    wall = time.time() - started
    if proc.returncode != 0 and not stopped:
        tail = (folder / "train.log").read_text().strip().splitlines()[-3:]
        raise RuntimeError(f"flapmav train ({case.algo}, seed {seed}) failed: {' | '.join(tail)}")
    curve = _curve(folder / "evaluations.csv")
    meta = json.loads((folder / "train_meta.json").read_text()) if (folder / "train_meta.json").exists() else None
    first = next((r for r in curve if r["reached"]), None)
    best = min(curve, key=lambda r: r["rms_error_m"]) if curve else None
    steps = meta["timesteps"] if meta else (curve[-1]["steps"] if curve else 0)
    if meta:
        process, learn = meta["process_s"], meta["learn_s"]
        shares = {
            "startup_share": (process - learn) / process,
            "env_share": meta["env_s"] / process,
            "eval_share": meta["eval_s"] / process,
        }
        shares["learner_share"] = 1.0 - sum(shares.values())
        per_s = steps / learn
    else:  # stopped: the evaluations' clocks say what they can
        last = curve[-1] if curve else None
        shares = dict.fromkeys(("startup_share", "env_share", "eval_share", "learner_share"))
        per_s = last["steps"] / last["train_s"] if last and last["train_s"] > 0 else None
    level = curve[0] if curve else None
    row = {
        "learner": case.label,
        "task": case.task,
        "seed": seed,
        "reached": first is not None,
        "time_to_mim_s": first["wall_s"] if first else None,
        "steps_to_mim": first["steps"] if first else None,
        "steps": steps,
        "wall_s": wall,
        "steps_per_s": per_s,
        **shares,
        "best_rms_error_m": best["rms_error_m"] if best else None,
        "best_energy_J": best["energy_J"] if best else None,
        "mim_rms_error_m": level["mim_rms_error_m"] if level else None,
        "mim_energy_J": level["mim_energy_J"] if level else None,
        "stopped": stopped,
    }
    return row, [
        {"learner": case.label, "task": case.task, "seed": seed} | {k: r[k] for k in CURVE_COLUMNS[3:]} for r in curve
    ]


def _curve(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    with path.open() as fh:
        return [
            {k: (v == "True") if k == "reached" else float(v) for k, v in r.items()} | {"steps": int(r["steps"])}
            for r in csv.DictReader(fh)
        ]


def run(
    cases: Sequence[Case],
    runs: Path,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Every case with each of its seeds, one after the other (each alone on the machine);
    the rows of training.csv and curves.csv. Each run's own folder is
    ``runs/<label>-<task>/seed<S>``."""
    rows: list[dict[str, Any]] = []
    curves: list[dict[str, Any]] = []
    jobs = [(c, s) for c in cases for s in c.seeds]
    for i, (case, seed) in enumerate(jobs):
        slug = "".join(ch if ch.isalnum() else "-" for ch in f"{case.label}-{case.task}".lower())
        row, curve = run_case(case, seed, runs / slug / f"seed{seed}")
        rows.append(row)
        curves += curve
        if progress is not None:
            got = f"reached MIM in {row['time_to_mim_s']:.1f} s" if row["reached"] else "did not reach MIM"
            progress(f"[{i + 1}/{len(jobs)}] {case.label} on {case.task}, seed {seed}: {got} ({row['wall_s']:.0f} s)")
    return rows, curves


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values)


def markdown(rows: Sequence[dict[str, Any]], machine: str, target_s: float) -> str:
    """The table per learner and task (with every seed's time-to-MIM), and the target."""
    lines = [
        f"Machine: {machine}. Every run is a process of its own, timed from its start; time-to-MIM is the wall time "
        "at the end of the first evaluation (five episodes) that reaches MIM's mean RMS error at no more than its "
        "mean energy.",
        "",
        "| learner | task | runs | reached | time-to-MIM (s), mean | each seed (s) | steps to MIM, mean | steps/s "
        "| start | environment | evaluations | learner | best RMS error (cm) | MIM's (cm) |",
        "|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["learner"], r["task"]), []).append(r)
    for (name, task), group in groups.items():
        hit = [r for r in group if r["reached"]]
        every = " / ".join(f"{r['time_to_mim_s']:.1f}" if r["reached"] else "–" for r in group)
        mean_t = f"{_mean([r['time_to_mim_s'] for r in hit]):.1f}" if len(hit) == len(group) else "–"
        mean_steps = f"{_mean([r['steps_to_mim'] for r in hit]):,.0f}" if hit else "–"
        rates = [r["steps_per_s"] for r in group if r["steps_per_s"]]

        best = [r["best_rms_error_m"] for r in group if r["best_rms_error_m"] is not None]
        mim = group[0]["mim_rms_error_m"]
        lines.append(
            f"| {name} | {task} | {len(group)} | {len(hit)}/{len(group)} | {mean_t} | {every} | {mean_steps} "
            f"| {f'{_mean(rates):,.0f}' if rates else '–'} | {_share(group, 'startup_share')} | {_share(group, 'env_share')} "
            f"| {_share(group, 'eval_share')} | {_share(group, 'learner_share')} | {f'{min(best) * 100:.2f}' if best else '–'} "
            f"| {f'{mim * 100:.2f}' if mim is not None else '–'} |"
        )
    lines += [
        "",
        "A mean is given only where every seed reached MIM's level; – marks a seed that did not within its budget. "
        "The shares are of the process's wall time (start: imports, environments, MIM's level; the learner: the rest).",
    ]
    fastest = _fastest(rows, "Hover")
    if fastest is not None:
        best_name, best_s, n = fastest
        met = "yes" if best_s <= target_s else "**no**"
        lines += [
            "",
            "| target | measured | met |",
            "|---|---|---|",
            f"| Hover: time-to-MIM ≤ {target_s:.0f} s, mean over every seed | {best_name}: {best_s:.1f} s ({n} seeds) | {met} |",
        ]
    return "\n".join(lines) + "\n"


def _share(group: Sequence[dict[str, Any]], key: str) -> str:
    got = [r[key] for r in group if r[key] is not None]
    return f"{_mean(got):.0%}" if got else "–"


def _fastest(rows: Sequence[dict[str, Any]], task: str) -> tuple[str, float, int] | None:
    """The learner with the least mean time-to-MIM on ``task`` among those whose every seed
    reached it."""
    best = None
    names = dict.fromkeys(r["learner"] for r in rows if r["task"] == task)
    for name in names:
        group = [r for r in rows if r["learner"] == name and r["task"] == task]
        if all(r["reached"] for r in group):
            mean_t = _mean([r["time_to_mim_s"] for r in group])
            if best is None or mean_t < best[1]:
                best = (name, mean_t, len(group))
    return best
