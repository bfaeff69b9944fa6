"""Training that survives being killed, measured: each trainer is started, killed with
SIGKILL (its whole process group, Ray's processes included) after its first checkpoint,
halfway to the next one (once it has logged half a checkpoint interval more), and resumed
with ``--resume`` until it reaches its total step count.

    python training/kill_resume.py --out training/results/reliability

Writes ``kill_resume.csv`` and ``kill_resume.md``: per trainer, the steps logged before the
kill, the checkpoint the resumed run started from, the steps lost (logged before the kill
but not in that checkpoint, so trained again: at most the checkpoint interval, by
construction of the checkpoints, and checked), and whether the run reached its total.
The steps logged are those in ``progress.csv`` at the instant of the kill; a rollout in
flight and not yet logged is lost too and not counted, so ``lost_steps`` is a lower bound
by up to one rollout (``rollout_steps``).

Requires the ``train`` extra (and ``scale`` for the RLlib trainer).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
COLUMNS = (
    "trainer", "total_timesteps", "checkpoint_every", "rollout_steps", "logged_at_kill", "resumed_from",
    "lost_steps", "final_timesteps", "reached_total", "within_interval", "seconds",
)  # fmt: skip


@dataclass
class Outcome:
    """One trainer killed and resumed."""

    trainer: str
    total_timesteps: int
    checkpoint_every: int
    rollout_steps: int
    logged_at_kill: int
    resumed_from: int
    lost_steps: int
    final_timesteps: int
    reached_total: bool
    within_interval: bool
    seconds: float


def _command(trainer: str, out: Path, timesteps: int, every: int, num_envs: int, n_steps: int) -> list[str]:
    script = {"sb3": "train_ppo.py", "rllib": "train_rllib.py"}[trainer]
    ppo = [
        "--set",
        f"ppo.n_steps={n_steps}",
        "--set",
        f"ppo.batch_size={n_steps * num_envs // 2}",
        "--set",
        "ppo.n_epochs=2",
    ]
    return [
        sys.executable, str(HERE / script), "--config", str(HERE / "configs" / "hover.toml"), "--out", str(out),
        "--timesteps", str(timesteps), "--num-envs", str(num_envs), "--seed", "0", "--quiet",
        "--set", f"checkpoint_every={every}", *ppo,
    ]  # fmt: skip


def _checkpoint_steps(trainer: str, out: Path) -> int | None:
    """The steps of the newest checkpoint on disk, if any."""
    if trainer == "sb3":
        found = [
            int(m.group(1))
            for p in (out / "checkpoints").glob("model_*_steps.zip")
            if (m := re.search(r"model_(\d+)_steps", p.name))
        ]
        return max(found, default=None)
    try:
        return int(json.loads((out / "checkpoint" / "flapmav_progress.json").read_text())["timesteps"])
    except (FileNotFoundError, ValueError, KeyError):
        return None


def _logged_steps(out: Path) -> int:
    try:
        with (out / "progress.csv").open() as fh:
            return max(
                (int(float(r["time/total_timesteps"])) for r in csv.DictReader(fh) if r.get("time/total_timesteps")),
                default=0,
            )
    except (FileNotFoundError, ValueError, KeyError):
        return 0


def group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def kill_and_resume(
    trainer: str,
    out: Path,
    *,
    timesteps: int,
    every: int,
    num_envs: int = 4,
    n_steps: int = 128,
    timeout_s: float = 600,
) -> Outcome:
    """Starts ``trainer`` ("sb3" or "rllib") into ``out``, SIGKILLs its process group right
    after its first checkpoint, resumes it to the end and returns what was lost."""
    cmd = _command(trainer, out, timesteps, every, num_envs, n_steps)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    with (out / "killed.log").open("w") as log:
        first = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.time() + timeout_s

        def wait(until: Callable[[], bool], what: str) -> None:
            while not until():
                if first.poll() is not None:
                    raise RuntimeError(f"{trainer} ended before {what}:\n{(out / 'killed.log').read_text()[-3000:]}")
                if time.time() > deadline:
                    raise TimeoutError(f"{trainer}: not {what} within {timeout_s} s")
                time.sleep(0.02)

        wait(lambda: _checkpoint_steps(trainer, out) is not None, "its first checkpoint")
        first_checkpoint = _checkpoint_steps(trainer, out) or 0
        wait(lambda: _logged_steps(out) >= first_checkpoint + every // 2, "half an interval past it")
        logged = _logged_steps(out)
        os.killpg(first.pid, signal.SIGKILL)
        first.wait(timeout=60)
        for _ in range(200):  # the group's other processes (Ray's) go with it
            if group_gone(first.pid):
                break
            time.sleep(0.05)
        else:
            raise RuntimeError(f"{trainer}: processes of group {first.pid} outlived SIGKILL")
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait()
    again = subprocess.run(
        [*cmd, "--resume"], capture_output=True, text=True, timeout=timeout_s, start_new_session=True
    )
    if again.returncode != 0:
        raise RuntimeError(f"{trainer} --resume failed:\n{again.stdout[-2000:]}{again.stderr[-3000:]}")
    m = re.search(r"resuming from .* at (\d+) steps", again.stdout)
    if m is None:
        raise RuntimeError(f"{trainer} --resume did not resume from a checkpoint:\n{again.stdout[-2000:]}")
    resumed = int(m.group(1))
    final = int(json.loads((out / "train_meta.json").read_text())["timesteps"])
    lost = max(0, logged - resumed)
    return Outcome(
        trainer=trainer,
        total_timesteps=timesteps,
        checkpoint_every=every,
        rollout_steps=n_steps * num_envs,
        logged_at_kill=logged,
        resumed_from=resumed,
        lost_steps=lost,
        final_timesteps=final,
        reached_total=final >= timesteps,
        within_interval=lost <= every,
        seconds=round(time.time() - t0, 1),
    )


def markdown(rows: list[Outcome]) -> str:
    """The table of the reliability page (docs/results/reliability.md)."""
    lines = [
        "| trainer | total steps | checkpoint every | logged at the kill | resumed from | steps lost | reached total | lost ≤ interval |",
        "|---|---:|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.trainer} | {r.total_timesteps} | {r.checkpoint_every} | {r.logged_at_kill} | {r.resumed_from} | "
            f"{r.lost_steps} | {'yes' if r.reached_total else 'no'} | {'yes' if r.within_interval else 'no'} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="where kill_resume.csv and .md go")
    parser.add_argument("--trainers", default="sb3,rllib", help="comma-separated: sb3, rllib")
    parser.add_argument("--timesteps", type=int, default=8192)
    parser.add_argument("--checkpoint-every", type=int, default=2048)
    parser.add_argument("--work", type=Path, help="the runs' folder (default: <out>/kill_resume_runs, removed after)")
    args = parser.parse_args(argv)
    trainers = args.trainers.split(",")
    if bad := [t for t in trainers if t not in ("sb3", "rllib")]:
        parser.error(f"--trainers: unknown {bad}; allowed: sb3, rllib")
    if args.checkpoint_every <= 0 or args.timesteps <= args.checkpoint_every:
        parser.error(f"--timesteps = {args.timesteps} must exceed --checkpoint-every = {args.checkpoint_every} > 0")
    import shutil

    work = args.work or args.out / "kill_resume_runs"
    rows = []
    for t in trainers:
        shutil.rmtree(work / t, ignore_errors=True)
        print(f"{t}: training, to be killed after its first checkpoint ...", flush=True)
        rows.append(kill_and_resume(t, work / t, timesteps=args.timesteps, every=args.checkpoint_every))
        print(f"{t}: lost {rows[-1].lost_steps} steps, reached {rows[-1].final_timesteps}", flush=True)
    if args.work is None:
        shutil.rmtree(work, ignore_errors=True)
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "kill_resume.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(asdict(r) for r in rows)
    (args.out / "kill_resume.md").write_text(markdown(rows))
    print(markdown(rows))
    return 0 if all(r.reached_total and r.within_interval for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
