"""Learning curves and the training table of saved policies.

    python training/plot_learning.py training/policies/hover training/policies/takeoff_descent \
        --out training/results/evaluation/learning_curves.png

Reads each folder's ``progress.csv`` (SB3's CSV log) and ``train_meta.json`` (written by
train_ppo.py). Writes the plot, and beside it ``training.md``: per policy the environment,
seed, steps, wall time, hardware and versions.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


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
    fig, axes = plt.subplots(1, len(args.policies), figsize=(6 * len(args.policies), 4), constrained_layout=True, squeeze=False)
    lines = [
        "| policy | environment | seed | steps | wall time | hardware | versions |",
        "|---|---|---:|---:|---:|---|---|",
    ]
    for ax, folder in zip(axes[0], args.policies):
        meta = json.loads((folder / "train_meta.json").read_text())
        steps, reward = curve(folder)
        ax.plot(steps, reward)
        ax.set(xlabel="environment steps", ylabel="mean episode return", title=f"{meta['env_id']} (seed {meta['seed']})")
        ax.grid(alpha=0.3)
        v = meta["versions"]
        lines.append(
            f"| {folder.name} | {meta['env_id']} | {meta['seed']} | {meta['timesteps']:,} | {meta['wall_time_s'] / 60:.1f} min "
            f"| {meta['hardware']} | torch {v['torch']}, SB3 {v['stable_baselines3']}, gymnasium {v['gymnasium']} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    (args.out.parent / "training.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} and {args.out.parent / 'training.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
