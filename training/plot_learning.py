"""Learning curves and the training table of saved policies.

    python training/plot_learning.py training/policies/hover training/policies/takeoff_descent \
        --out training/results/evaluation/learning_curves.png

Reads each folder's ``progress.csv`` (SB3's CSV log) and ``train_meta.json`` (written by
train_ppo.py). Writes the plot (drawn by :mod:`flapmav_env.plots.learning`), and beside it
``training.md``: per policy the environment, seed, steps, wall time, hardware and versions.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from flapmav_env.plots.learning import plot_learning_curves


def curve(folder: Path) -> tuple[list[float], list[float]]:
    steps, reward = [], []
    with (folder / "progress.csv").open() as fh:
        for row in csv.DictReader(fh):
            if row.get("rollout/ep_rew_mean"):
                steps.append(float(row["time/total_timesteps"]))
                reward.append(float(row["rollout/ep_rew_mean"]))
    return steps, reward


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policies", type=Path, nargs="+")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    lines = [
        "| policy | environment | seed | steps | wall time | hardware | versions |",
        "|---|---|---:|---:|---:|---|---|",
    ]
    curves = []
    for folder in args.policies:
        meta = json.loads((folder / "train_meta.json").read_text())
        steps, reward = curve(folder)
        curves.append((f"{meta['env_id']} (seed {meta['seed']})", steps, reward))
        v = meta["versions"]
        lines.append(
            f"| {folder.name} | {meta['env_id']} | {meta['seed']} | {meta['timesteps']:,} | {meta['wall_time_s'] / 60:.1f} min "
            f"| {meta['hardware']} | torch {v['torch']}, SB3 {v['stable_baselines3']}, gymnasium {v['gymnasium']} |"
        )
    plot_learning_curves(curves, args.out)
    (args.out.parent / "training.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} and {args.out.parent / 'training.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
