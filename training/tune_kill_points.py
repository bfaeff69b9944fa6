"""A Tune sweep killed at every stage of a checkpoint's writing, and resumed each time:
does the resume complete, and does it rerun finished trials?

    python training/tune_kill_points.py --out training/results/reliability

One small SB3 sweep (``--trials`` trials of ``--timesteps`` steps, a checkpoint every 256,
one trial at a time) is started and killed with SIGKILL (its whole process group, Ray's
processes included) at a chosen point, then resumed with ``--resume`` and killed again at
the next point, and so on; the last resume runs it to the end. A point is a stage of
training/tune_sweep.py's test seam (``FLAPMAV_TUNE_KILL_AT``: from the trial writing a
checkpoint, through Tune registering it, to the experiment state on storage naming it),
of a checkpoint in the middle of a run or of a run's last one, at once or some seconds
later. Each kill is aimed at the trial that is running: the first one the experiment
state does not hold as finished, with checkpoints enough left.

After each kill (once every process of the killed sweep is gone) the experiment state on
storage is read as ``--resume`` reads it (``tune_sweep.persisted_trials``): whether every
checkpoint it names exists (the bug this guards against: Tune deleted the checkpoint the
state named), which trials it holds as finished, and how many steps the killed trial had
checkpointed beyond the one it will restart from (trained again: ``redone_steps``). The
next run tells whether the resume worked (it was killed at its own point, or finished)
and whether a finished trial ran again (its ``result.json`` changed).

Writes ``tune_kill_points.csv`` (a row a kill) and ``tune_kill_points.md`` (a row a kill
point, over ``--runs`` runs of the whole sequence, each with its own training seeds).
Local only: each sweep starts its own Ray instance, in a session of its own, which is
killed by its process group's id and waited for, process by process. Requires the
``train`` and ``scale`` extras.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from kill_resume import group_gone  # noqa: E402
from tune_sweep import KILL_AT, KillPoint, Persisted  # noqa: E402

EVERY = 256  # steps between checkpoints (4 vehicles x 64 steps a rollout)
#: The kill points: (stage, checkpoint, delay s); checkpoint N is the Nth the trial reports
#: in that run (``started`` comes once, before any), 0 its last (its finished run's).
POINTS = (
    ("started", 1, 0.0), ("staged", 3, 0.0), ("reported", 3, 0.0), ("result", 3, 0.0), ("registered", 3, 0.0),
    ("pruned", 3, 0.0), ("persisted", 3, 0.0), ("reported", 3, 0.5),
    ("registered", 0, 0.0), ("persisted", 0, 0.0), ("complete", 0, 0.0),
)  # fmt: skip
COLUMNS = (
    "run", "seed", "point", "kill_at", "killed", "seconds_to_kill", "state_readable", "named_checkpoint", "named_exists",
    "finished_at_kill", "redone_steps", "resumed", "reruns", "resume_error",
)  # fmt: skip


def label(stage: str, n: int, delay_s: float) -> str:
    """A kill point's name, without its trial: ``registered@3``, ``reported@3+0.3s``, ``complete@last``."""
    return f"{stage}@{n or 'last'}" + (f"+{delay_s:g}s" if delay_s else "")


def parse_label(text: str) -> tuple[str, int, float]:
    """The inverse of :func:`label`, or the reason it is not one."""
    m = re.fullmatch(r"(\w+)@(\d+|last)(?:\+([0-9.]+)s?)?", text)
    if m is None:
        raise ValueError(
            f"{text!r} is not STAGE@N or STAGE@last, optionally +SECONDS (e.g. registered@3, reported@3+0.3)"
        )
    stage, n, delay = m.group(1), 0 if m.group(2) == "last" else int(m.group(2)), float(m.group(3) or 0)
    KillPoint.parse(f"{stage}:t:{n or 'last'}" + (f"+{delay:g}" if delay else ""))  # the seam's own checks
    if n == 0 and stage == "started":
        raise ValueError(f"{text!r}: 'started' comes before any checkpoint: use started@1")
    if n == 0 and stage == "reported":
        raise ValueError(
            f"{text!r}: a trial's last report does not return (Tune stops the trial while it waits): use result@last"
        )
    return stage, n, delay


# Processes


def session_processes(sid: int) -> list[int]:
    """The live processes of session ``sid`` (zombies, which nothing may reap here, aside)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] != "Z" and int(fields[3]) == sid:
            found.append(int(stat.parent.name))
    return found


def wait_gone(pid: int, grace_s: float = 30.0) -> float:
    """Waits until the process group and then the whole session that ``pid`` led are gone,
    and returns how long that took. Ray's workers have process groups of their own in that
    session and die once their raylet has: any still alive after ``grace_s`` is killed, by
    its id, and the wait fails."""
    t0 = time.time()
    while time.time() - t0 < grace_s:
        if group_gone(pid) and not session_processes(pid):
            return time.time() - t0
        time.sleep(0.05)
    left = session_processes(pid)
    for p in left:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass
    raise RuntimeError(f"processes {left} of the killed sweep's session {pid} outlived it by {grace_s:g} s")


@dataclass
class Ended:
    """How one run of the sweep ended."""

    returncode: int | None  # -9: killed (by the seam); None: timed out
    seconds: float
    log: str


def run_once(cmd: list[str], log: Path, kill_at: KillPoint | None, timeout_s: float) -> Ended:
    """Runs the sweep ``cmd`` in a session of its own (the seam needs it), with the seam set to
    ``kill_at``; waits for it to end and for all its processes to be gone."""
    env = {k: v for k, v in os.environ.items() if k != KILL_AT} | ({KILL_AT: str(kill_at)} if kill_at else {})
    t0 = time.time()
    with log.open("w") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True, env=env)
    try:
        rc: int | None = proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        rc = None
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        wait_gone(proc.pid)
    return Ended(rc, time.time() - t0, log.read_text(errors="replace"))


# What the storage holds


def checkpoint_steps(folder: Path) -> int:
    """The steps a checkpoint of tune_sweep.py's trials holds: a finished run's
    (train_meta.json), or its SB3 checkpoint's (checkpoints/model_<steps>_steps.zip)."""
    try:
        return int(json.loads((folder / "train_meta.json").read_text())["timesteps"])
    except (FileNotFoundError, ValueError, KeyError):
        pass
    found = [
        int(m.group(1))
        for f in (folder / "checkpoints").glob("model_*_steps.zip")
        if (m := re.search(r"model_(\d+)_steps", f.name))
    ]
    return max(found, default=0)


@dataclass
class Snapshot:
    """The experiment on storage, between two runs."""

    trials: dict[str, Persisted] | None  # as --resume reads them; None: no state (or unreadable)
    missing: list[str] = field(default_factory=list)  # checkpoints the state names that do not exist
    results: dict[str, str] = field(default_factory=dict)  # each trial's result.json
    newest_steps: dict[str, int] = field(default_factory=dict)  # of its newest checkpoint on storage
    named_steps: dict[str, int] = field(default_factory=dict)  # of the checkpoint the state names

    def finished(self) -> list[str]:
        return sorted(t for t, p in (self.trials or {}).items() if p.status == "TERMINATED")


def snapshot(experiment: Path) -> Snapshot:
    import pyarrow.fs
    from tune_sweep import checkpoint_index, persisted_trials

    fs, path = pyarrow.fs.FileSystem.from_uri(str(experiment))
    snap = Snapshot(persisted_trials(fs, path) if experiment.exists() else None)
    for trial_dir in sorted(d for d in experiment.glob("*") if d.is_dir()) if experiment.exists() else []:
        folders = sorted(
            (d for d in trial_dir.glob("checkpoint_*") if d.is_dir()), key=lambda d: checkpoint_index(d.name)
        )
        snap.newest_steps[trial_dir.name] = checkpoint_steps(folders[-1]) if folders else 0
        result = trial_dir / "result.json"
        snap.results[trial_dir.name] = result.read_text() if result.exists() else ""
    for trial, p in (snap.trials or {}).items():
        if p.checkpoint is not None:
            folder = experiment / trial / p.checkpoint
            if folder.is_dir():
                snap.named_steps[trial] = checkpoint_steps(folder)
            else:
                snap.missing.append(f"{trial}/{p.checkpoint}")
    return snap


def aim(order: list[str], snap: Snapshot, timesteps: int, n: int) -> str | None:
    """The trial to kill at its ``n``-th checkpoint of the next run (0: its last): the first
    the state does not hold as finished with more than ``n`` checkpoints still to report."""
    for trial in order:
        p = (snap.trials or {}).get(trial)
        if p is not None and p.status == "TERMINATED":
            continue
        left = (timesteps - snap.named_steps.get(trial, 0)) // EVERY + 1  # its checkpoints, then its last
        if n == 0 or left > n:
            return trial
    return None


# One sequence of kills


@dataclass
class Kill:
    """One kill and the resume after it (a row of tune_kill_points.csv)."""

    run: int
    seed: int
    point: str
    kill_at: str
    killed: bool = False
    seconds_to_kill: float = 0.0
    state_readable: bool = False
    named_checkpoint: str = ""
    named_exists: bool = False
    finished_at_kill: int = 0
    redone_steps: int = 0
    resumed: bool = False
    reruns: int = 0
    resume_error: str = ""


def _error(log: str) -> str:
    """The line of a run's log that says why it failed."""
    for pattern in ("Could not recover", "errored", "Error", "FAILED", "Traceback"):
        for line in log.splitlines():
            if pattern in line:
                return line.strip()[:200]
    return log.strip().splitlines()[-1][:200] if log.strip() else "no output"


def sweep_text(trials: int, timesteps: int, seed: int) -> str:
    """The sweep file: ``trials`` small hover runs (seeds ``seed``, ``seed + 1``, ...)."""
    overrides = [
        "env.threads=1",
        "num_envs=4",
        "ppo.n_steps=64",
        "ppo.batch_size=128",
        "ppo.n_epochs=1",
        f"checkpoint_every={EVERY}",
        f"total_timesteps={timesteps}",
    ]
    return (
        f'trainer = "sb3"\nseeds = {list(range(seed, seed + trials))}\noverrides = {json.dumps(overrides)}\n'
        '[[group]]\nname = "kp"\nconfig = "hover.toml"\n'
    )


def run_points(
    points: list[tuple[str, int, float]],
    work: Path,
    *,
    run: int,
    seed: int,
    trials: int,
    timesteps: int,
    timeout_s: float,
    tick: Callable[[], object] = lambda: None,
) -> tuple[list[Kill], dict[str, object]]:
    """Starts the sweep and kills it at each of ``points`` in turn (resuming it after each),
    then resumes it to the end; returns a :class:`Kill` per point and the end's checks."""
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    (work / "kp.toml").write_text(sweep_text(trials, timesteps, seed))
    storage, out = work / "tune", work / "policies"
    cmd = [sys.executable, str(HERE / "tune_sweep.py"), str(work / "kp.toml"), "--out", str(out), "--storage", str(storage),
           "--no-evaluate", "--max-concurrent", "1", "--quiet"]  # fmt: skip
    order = [f"kp_seed{s}" for s in range(seed, seed + trials)]
    experiment = storage / "kp"
    kills: list[Kill] = []
    before = Snapshot(None)
    for i, (stage, n, delay) in enumerate(points + [("", -1, 0.0)]):  # the last run goes to the end
        trial = aim(order, before, timesteps, n) if n >= 0 else None
        at = KillPoint(stage, trial, n, delay) if trial is not None else None
        ended = run_once([*cmd, *(["--resume"] if i else [])], work / f"run{i:02d}.log", at, timeout_s)
        tick()
        after = snapshot(experiment)
        if kills:  # this run was the resume of the previous kill
            last = kills[-1]
            last.resumed = ended.returncode in (0, -signal.SIGKILL) and not re.search(
                r"Could not recover|errored", ended.log
            )
            last.reruns = sum(after.results.get(t) != before.results.get(t) for t in before.finished())
            last.resume_error = "" if last.resumed else _error(ended.log)
        if n < 0:
            break
        kill = Kill(run, seed, label(stage, n, delay), str(at) if at else "(no trial left to aim at)")
        kills.append(kill)
        kill.killed = ended.returncode == -signal.SIGKILL
        kill.seconds_to_kill = round(ended.seconds, 1)
        if not kill.killed:  # the sweep ended (or failed) before the point: nothing left to resume
            kill.resume_error = "the sweep ended before the point" if ended.returncode == 0 else _error(ended.log)
            break
        kill.state_readable = after.trials is not None
        persisted = (after.trials or {}).get(str(trial))
        kill.named_checkpoint = (persisted.checkpoint or "none") if persisted else "no state"
        kill.named_exists = after.trials is not None and not after.missing
        kill.finished_at_kill = len(after.finished())
        kill.redone_steps = max(0, after.newest_steps.get(str(trial), 0) - after.named_steps.get(str(trial), 0))
        before = after
    return kills, end_checks(experiment, out, order, timesteps)


def end_checks(experiment: Path, out: Path, order: list[str], timesteps: int) -> dict[str, object]:
    """What the finished sweep left: every policy at its total, one checkpoint a trial."""
    policies = {t: checkpoint_steps(out / "kp" / f"seed{t.removeprefix('kp_seed')}") for t in order}
    left = {t: len(list((experiment / t).glob("checkpoint_*"))) for t in order}
    return {"completed": all(s == timesteps for s in policies.values()), "policies": policies, "checkpoints_left": left}


# Tables


def markdown(kills: list[Kill], runs: int, seconds: float, command: str) -> str:
    """A row a kill point, over the runs."""
    lines = [
        "| kill point | runs | killed | state names existing checkpoints | resumed | finished trials rerun | steps redone (max) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for point in dict.fromkeys(k.point for k in kills):
        rows = [k for k in kills if k.point == point]
        killed = [k for k in rows if k.killed]
        lines.append(
            f"| `{point}` | {len(rows)} | {len(killed)} | {sum(k.named_exists for k in killed)} | {sum(k.resumed for k in killed)} | "
            f"{sum(k.reruns for k in killed)} | {max((k.redone_steps for k in killed), default=0)} |"
        )
    killed = [k for k in kills if k.killed]
    lines += [
        "",
        f"{len(killed)} kills at {len(dict.fromkeys(k.point for k in kills))} kill points over {runs} run(s); "
        f"{sum(k.resumed for k in killed)} resumed, {sum(k.reruns for k in killed)} finished trial(s) rerun; {seconds / 60:.1f} min "
        f"(`{command}`). A point is a stage of the seam at a trial's Nth checkpoint of that run or at its last; "
        "*state names existing checkpoints*: every checkpoint the experiment state on storage named just after the kill existed; "
        "*resumed*: the next `--resume` ran on (to its own kill point, or to the end) with no trial failing to restore; "
        "*finished trials rerun*: trials the state held as finished whose results changed in that resume; "
        "*steps redone*: steps the killed trial had checkpointed past the checkpoint the state named, so trained again.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", type=Path, default=HERE / "results" / "reliability", help="where tune_kill_points.csv and .md go"
    )
    parser.add_argument(
        "--points",
        help="comma-separated kill points (default: all of POINTS), e.g. registered@3,reported@3+0.3,complete@last",
    )
    parser.add_argument("--runs", type=int, default=1, help="runs of the whole sequence, each with its own seeds")
    parser.add_argument("--seed", type=int, default=0, help="the first run's first training seed")
    parser.add_argument(
        "--trials", type=int, help="trials in the sweep (default: one a last-checkpoint kill point, plus one)"
    )
    parser.add_argument("--timesteps", type=int, default=3072, help=f"each trial's steps (a checkpoint every {EVERY})")
    parser.add_argument("--timeout", type=float, default=300, help="seconds a run of the sweep may take")
    parser.add_argument(
        "--work",
        type=Path,
        help="the sweeps' folder (default: a temporary one, removed after unless a kill point failed)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        points = [parse_label(p) for p in args.points.split(",")] if args.points else list(POINTS)
    except ValueError as e:
        parser.error(f"--points: {e}")
    if args.runs < 1:
        parser.error(f"--runs = {args.runs} must be at least 1")
    if args.seed < 0:
        parser.error(f"--seed = {args.seed} must be >= 0")
    if args.timesteps < 4 * EVERY or args.timesteps % EVERY:
        parser.error(f"--timesteps = {args.timesteps} must be a multiple of {EVERY}, at least {4 * EVERY}")
    if args.timeout <= 0:
        parser.error(f"--timeout = {args.timeout:g} must be > 0")
    trials = args.trials or sum(n == 0 for _, n, _ in points) + 1
    if trials < 1:
        parser.error(f"--trials = {trials} must be at least 1")
    from tqdm import tqdm

    work = args.work or Path(tempfile.mkdtemp(prefix="flapmav-kill-points-"))
    kills: list[Kill] = []
    ends = []
    t0 = time.time()
    with tqdm(total=args.runs * (len(points) + 1), unit="run", desc="kill points", disable=args.quiet) as bar:
        for r in range(args.runs):
            seed = args.seed + r * trials
            found, end = run_points(
                points,
                work / f"run{r}",
                run=r,
                seed=seed,
                trials=trials,
                timesteps=args.timesteps,
                timeout_s=args.timeout,
                tick=bar.update,
            )
            kills += found
            ends.append(end)
            if args.quiet:
                print(
                    f"run {r}: {sum(k.killed for k in found)} kills, {sum(k.resumed for k in found)} resumed, completed: {end['completed']}",
                    flush=True,
                )
    seconds = time.time() - t0
    ok = all(k.killed and k.named_exists and k.resumed and not k.reruns for k in kills) and len(
        kills
    ) == args.runs * len(points)
    ok = ok and all(e["completed"] for e in ends)
    if args.work is None and ok:
        shutil.rmtree(work, ignore_errors=True)
    elif not ok:
        print(f"the sweeps' logs and storage are in {work}", file=sys.stderr)
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "tune_kill_points.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(asdict(k) for k in kills)
    command = "python training/tune_kill_points.py" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:])
    )
    text = markdown(kills, args.runs, seconds, command)
    (args.out / "tune_kill_points.md").write_text(text)
    print(
        text
        + "\n".join(
            f"run {i}: completed {e['completed']}, checkpoints left {e['checkpoints_left']}" for i, e in enumerate(ends)
        )
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
