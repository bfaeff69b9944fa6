"""Learning curves and the training table of saved policies.

    python training/plot_learning.py training/policies/study \
        --out training/results/evaluation/learning_curves.png

Each argument is a policy, a group of ``seed<S>/`` policies or a study of groups
(:func:`flapmav_env.study.evaluation.policy_folders`); policies of one name
(:func:`flapmav_env.study.evaluation.policy_names`) form one curve. Reads each policy's
``progress.csv`` (SB3's CSV log, or train_rllib.py's with SB3's column names) and
``train_meta.json`` (written by train_ppo.py or train_rllib.py). Writes
the plot (drawn by :mod:`flapmav_env.plots.learning`): per group the mean episode return
over its seeds, interpolated onto common steps, with its 95 % bootstrap band. Beside it,
``training.md``: per group the environment, seeds, steps, wall time, hardware and versions,
and the study's wall time where a ``study.json`` says it.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from flapmav_env.plots.learning import Curve, plot_learning_curves
from flapmav_env.study.evaluation import policy_folders, policy_names
from flapmav_env.study.stats import bootstrap_ci

POINTS = 100  # steps of the common grid


def curve(folder: Path) -> tuple[list[float], list[float]]:
    steps, reward = [], []
    with (folder / "progress.csv").open() as fh:
        for row in csv.DictReader(fh):
            if row.get("rollout/ep_rew_mean"):
                steps.append(float(row["time/total_timesteps"]))
                reward.append(float(row["rollout/ep_rew_mean"]))
    return steps, reward


def group_curve(title: str, runs: list[tuple[list[float], list[float]]]) -> Curve:
    """The runs' returns interpolated onto POINTS steps up to the shortest run's end, their
    mean and its pointwise 95 % bootstrap interval."""
    first = max(r[0][0] for r in runs)
    last = min(r[0][-1] for r in runs)
    grid = np.linspace(first, last, POINTS) if last > first else np.array([last])
    values = np.array([np.interp(grid, s, v) for s, v in runs])
    bands = [bootstrap_ci(values[:, j]) for j in range(grid.size)]
    return Curve(
        title, grid.tolist(), values.mean(axis=0).tolist(), [b[0] for b in bands], [b[1] for b in bands], len(runs)
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policies", type=Path, nargs="+", help="policies, groups of seeds or studies")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    folders = [folder for path in args.policies for folder in policy_folders(path)]
    metas = [json.loads((folder / "train_meta.json").read_text()) for folder in folders]
    groups: dict[str, list[dict]] = {}
    for folder, meta, name in zip(folders, metas, policy_names(metas)):
        groups.setdefault(name, []).append({"meta": meta, "curve": curve(folder)})
    lines = [
        "| policy | environment | seeds | steps per run | wall time per run | hardware | versions |",
        "|---|---|---|---:|---:|---|---|",
    ]
    curves = []
    for name, runs in groups.items():
        metas = [r["meta"] for r in runs]
        curves.append(group_curve(name, [r["curve"] for r in runs]))
        walls = [m["wall_time_s"] / 60 for m in metas]
        steps = sorted({m["timesteps"] for m in metas})
        v = metas[0]["versions"]
        lines.append(
            f"| {name} | {metas[0]['env_id']} | {', '.join(str(m['seed']) for m in metas)} "
            f"| {', '.join(f'{s:,}' for s in steps)} | {np.mean(walls):.1f} min ({min(walls):.1f}-{max(walls):.1f}) "
            f"| {metas[0]['hardware']} | torch {v['torch']}, SB3 {v['stable_baselines3']}, gymnasium {v['gymnasium']}"
            + (f", Ray {v['ray']} |" if "ray" in v else " |")
        )
    for path in args.policies:
        if (path / "study.json").exists():
            study = json.loads((path / "study.json").read_text())
            at_a_time = f", {study['jobs']} at a time" if "jobs" in study else ""  # (Tune's studies: as CPUs allow)
            lines += [
                "",
                f"Training the study `{path.name}` took {study['wall_time_s'] / 60:.0f} min of wall time in all: "
                f"{study['runs_trained']} runs{at_a_time}, counting any that a config given more "
                "steps later trained again.",
            ]
    plot_learning_curves(curves, args.out)
    (args.out.parent / "training.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} and {args.out.parent / 'training.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
