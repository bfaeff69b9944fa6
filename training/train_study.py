"""Train the published study: the generalist at four energy weights, and the SCFM generalist.

    python training/train_study.py --out training/policies [--jobs 2] [--seeds 0 1 2 3 4]

- The study is ``STUDY``: per group a config of training/configs/ and its overrides. Every
  group is trained with every seed of ``--seeds`` (five by default), each run being
  training/train_ppo.py in its own process, ``--jobs`` at a time (each with one torch thread
  and one environment thread, so two jobs fill two cores).
- The runs are ordered seed by seed (every group's seed 0 first), so that a study cut short
  still has every group, with fewer seeds.
- A run writes its logs and checkpoints into ``training/runs/<group>/seed<S>/``; when it
  ends, its ``model.zip``, ``vecnormalize.pkl``, ``train_meta.json`` and ``progress.csv``
  are copied into ``<out>/<group>/seed<S>/``. A run whose copy is there with its full step
  count is skipped, and an interrupted one resumes from its last checkpoint, so running the
  command again continues the study.
- ``<out>/study.json`` records the groups, the seeds, the jobs, and the wall time and count
  of the runs trained, summed over the commands that continued the study.

One machine only: sweeps across machines belong on Ray Tune, not here.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from flapmav_env.config import ppo_config

HERE = Path(__file__).resolve().parent
#: The energy weights of the Pareto front (``w_energy`` of the environments).
ENERGY_WEIGHTS = (0.5, 2.0, 8.0, 32.0)
#: The weight at which the generalist and the SCFM generalist are compared: the
#: environments' default.
COMPARED_WEIGHT = 2.0
SAVED = ("model.zip", "vecnormalize.pkl", "train_meta.json", "progress.csv")


@dataclass(frozen=True)
class Group:
    """Policies trained alike but for their seed."""

    name: str
    config: str  # a file of training/configs/
    overrides: tuple[str, ...]


def _weight(w: float) -> str:
    return f"{w:g}"


STUDY: tuple[Group, ...] = (
    *(Group(f"mim_w{_weight(w)}", "generalist.toml", (f"env.w_energy={w}",)) for w in ENERGY_WEIGHTS),
    Group(f"scfm_w{_weight(COMPARED_WEIGHT)}", "generalist_scfm.toml", (f"env.w_energy={COMPARED_WEIGHT}",)),
)


def done(folder: Path, group: Group, timesteps: int | None) -> bool:
    """Whether ``folder`` holds a finished run of ``group``: its steps reach what the group's
    config asks for now (or ``timesteps``), so that a config given more steps trains again."""
    meta = folder / "train_meta.json"
    if not meta.exists() or not all((folder / f).exists() for f in SAVED):
        return False
    wanted = timesteps if timesteps is not None else ppo_config(HERE / "configs" / group.config, group.overrides)["total_timesteps"]
    return json.loads(meta.read_text())["timesteps"] >= wanted


def command(group: Group, seed: int, runs: Path, timesteps: int | None) -> list[str]:
    cmd = [sys.executable, str(HERE / "train_ppo.py"), "--config", str(HERE / "configs" / group.config)]
    cmd += ["--seed", str(seed), "--out", str(runs / group.name / f"seed{seed}"), "--quiet", "--resume"]
    cmd += [arg for o in (*group.overrides, "env.threads=1") for arg in ("--set", o)]
    if timesteps is not None:
        cmd += ["--timesteps", str(timesteps)]
    return cmd


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="where the finished policies go (training/policies)")
    parser.add_argument("--runs", type=Path, default=HERE / "runs", help="logs and checkpoints (training/runs)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time")
    parser.add_argument("--groups", nargs="+", help="only these groups (default: the whole STUDY)")
    parser.add_argument("--timesteps", type=int, help="override every run's total_timesteps (for a quick look)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs = {args.jobs} must be at least 1")
    names = [g.name for g in STUDY]
    unknown = sorted(set(args.groups or ()) - set(names))
    if unknown:
        parser.error(f"--groups {' '.join(unknown)}: not in the study ({', '.join(names)})")
    groups = [g for g in STUDY if not args.groups or g.name in args.groups]
    todo = [(g, s) for s in args.seeds for g in groups if not done(args.out / g.name / f"seed{s}", g, args.timesteps)]
    print(f"{len(todo)} of {len(groups) * len(args.seeds)} runs to train, {args.jobs} at a time", flush=True)
    t0 = time.time()

    def run(job: tuple[Group, int]) -> int:
        group, seed = job
        log = args.runs / group.name / f"seed{seed}" / "train.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        start = time.time()
        with log.open("a") as fh:
            code = subprocess.call(command(group, seed, args.runs, args.timesteps), stdout=fh, stderr=subprocess.STDOUT)
        if code == 0:
            dest = args.out / group.name / f"seed{seed}"
            dest.mkdir(parents=True, exist_ok=True)
            for f in SAVED:
                shutil.copy2(args.runs / group.name / f"seed{seed}" / f, dest / f)
        status = "done" if code == 0 else f"FAILED (exit {code}; see {log})"
        print(f"{group.name} seed {seed}: {status} in {(time.time() - start) / 60:.1f} min", flush=True)
        return code

    with ThreadPoolExecutor(args.jobs) as pool:
        codes = list(pool.map(run, todo))
    wall = time.time() - t0
    record = args.out / "study.json"
    before = json.loads(record.read_text()) if record.exists() else {"groups": {}, "seeds": [], "wall_time_s": 0.0, "runs_trained": 0}
    failed = sum(c != 0 for c in codes)
    trained = [g.name for g in groups]
    study = {  # what every command that trained into --out did, together
        "groups": {g.name: {"config": g.config, "overrides": list(g.overrides)} for g in STUDY if g.name in trained or g.name in before["groups"]},
        "seeds": sorted(set(before["seeds"]) | set(args.seeds)),
        "jobs": args.jobs,
        "wall_time_s": before["wall_time_s"] + wall,
        "runs_trained": before["runs_trained"] + len(todo) - failed,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    if todo:
        record.write_text(json.dumps(study, indent=2) + "\n")
    print(f"trained {len(todo) - failed} runs in {wall / 60:.1f} min" + (f"; {failed} failed" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
