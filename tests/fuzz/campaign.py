"""Coverage-guided fuzzing of flapmav's Python entry points with atheris (libFuzzer).

``python -m tests.fuzz.campaign --seconds S --out DIR [--targets a,b] [--quiet]`` runs each
target of :mod:`tests.fuzz.targets` in its own subprocess under atheris for S / (number of
targets) seconds, starting from the committed seed corpus ``tests/fuzz/corpus/<target>/``.
The flapmav Python modules are imported under ``atheris.instrument_imports()``, so the
coverage of their Python code guides the search; the Rust extension (``_core``) is the
release build and is **not** instrumented, so its branches guide nothing (a crash in it is
still caught: a panic surfaces as ``PanicException``, a segfault kills the child).

New corpus entries go to a temporary folder (not into the repo), and so do libFuzzer's
artifacts (``-artifact_prefix``). A new crashing input is copied into
``tests/fuzz/crashes/<target>/`` to be fixed and committed as a regression. Known bugs that
cannot be fixed here (``targets.KNOWN_ISSUES``) are tolerated during the search, so one of
them does not end it, and their committed inputs are replayed like any other.

``DIR/fuzz.csv`` has the columns ``target,engine,seconds,inputs,coverage,crashes_found,
crashes_open``: ``inputs`` is libFuzzer's last ``#N``, ``coverage`` its last ``cov:``,
``crashes_found`` the new crashes of this run plus the committed files of
``crashes/<target>/``, ``crashes_open`` those that still crash when replayed. ``fuzz.md``
is the same as a table. The exit status is 1 if any crash is open, 0 otherwise.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
CORPUS = HERE / "corpus"
CRASHES = HERE / "crashes"
COLUMNS = ("target", "engine", "seconds", "inputs", "coverage", "crashes_found", "crashes_open")
#: The target names (the keys of targets.TARGETS), without importing flapmav here.
TARGET_NAMES = (
    "config_toml",
    "config_json",
    "waypoints",
    "stroke_average",
    "trim",
    "env_step",
    "sb3_adapter",
    "server_request",
)
_STATUS = re.compile(r"^#(\d+)\s+(?:INITED|NEW|REDUCE|pulse|DONE|RELOAD)\b.*?(?:cov: (\d+))?", re.M)
_COV = re.compile(r"cov: (\d+)")
_RUNS = re.compile(r"^#(\d+)\s", re.M)
_DONE_RUNS = re.compile(r"Done (\d+) runs", re.M)


def _child(name: str, args: list[str]) -> None:
    """In the subprocess: the target ``name`` under atheris, with flapmav instrumented."""
    import atheris

    with atheris.instrument_imports(include=["flapmav_env", "tests.fuzz.targets"]):
        from tests.fuzz import targets
    fn = targets.TARGETS[name]
    tolerate = os.environ.get("FLAPMAV_FUZZ_TOLERATE_KNOWN") == "1"

    def one_input(data: bytes) -> None:
        try:
            fn(data)
        except Exception as err:  # PanicException is a BaseException: never tolerated
            if tolerate and targets.known_issue(name, err) is not None:
                return
            raise

    atheris.Setup([sys.argv[0], *args], one_input)
    atheris.Fuzz()


@dataclass
class Result:
    target: str
    seconds: float
    inputs: int
    coverage: int
    crashes_found: int
    crashes_open: int
    new_crashes: list[Path]

    def row(self) -> dict[str, object]:
        return {
            "target": self.target,
            "engine": "atheris",
            "seconds": round(self.seconds, 1),
            "inputs": self.inputs,
            "coverage": self.coverage,
            "crashes_found": self.crashes_found,
            "crashes_open": self.crashes_open,
        }


def parse_output(text: str) -> tuple[int, int]:
    """libFuzzer's last ``#N`` (inputs tried) and last ``cov:`` (coverage) in its output (0 if none)."""
    runs = [int(m) for m in _RUNS.findall(text)] + [int(m) for m in _DONE_RUNS.findall(text)]
    cov = [int(m) for m in _COV.findall(text)]
    return (max(runs) if runs else 0, cov[-1] if cov else 0)


_REPLAY = """
import sys
from tests.fuzz import targets
target = targets.TARGETS[sys.argv[1]]
for path in sys.argv[2:]:
    try:
        target(open(path, "rb").read())
    except BaseException:
        print("CRASH", path, flush=True)
    else:
        print("OK", path, flush=True)
"""


def still_crashing(name: str, paths: list[Path], timeout_s: float = 120.0) -> list[Path]:
    """Those of the inputs at ``paths`` that still crash target ``name``, replayed in a fresh
    process without tolerating known issues (in one process; an input that kills it, or
    hangs, and the ones after it, are replayed alone)."""
    if not paths:
        return []
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _REPLAY, name, *map(str, paths)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            env=_env(False),
        )
        verdicts = dict(
            line.split(" ", 1)[::-1] for line in proc.stdout.splitlines() if line.startswith(("OK ", "CRASH "))
        )
    except subprocess.TimeoutExpired:
        verdicts = {}
    if len(verdicts) == len(paths):
        return [p for p in paths if verdicts[str(p)] == "CRASH"]
    done = [p for p in paths if str(p) in verdicts]
    rest = [p for p in paths if str(p) not in verdicts]
    first, others = rest[0], rest[1:]
    alone = len(paths) == 1
    return (
        [p for p in done if verdicts[str(p)] == "CRASH"]
        + ([first] if alone else still_crashing(name, [first], timeout_s))
        + still_crashing(name, others, timeout_s)
    )


def _env(tolerate: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])])
    env["FLAPMAV_FUZZ_TOLERATE_KNOWN"] = "1" if tolerate else "0"
    env.setdefault("RAYON_NUM_THREADS", "1")
    return env


def run_target(name: str, seconds: float, work: Path, log: Path | None = None, tolerate: bool = True) -> Result:
    """One target under atheris for ``seconds`` (wall time, the import included), from its
    committed corpus into ``work``; its new crashes copied into ``crashes/<name>/``."""
    corpus = work / "corpus" / name
    artifacts = work / "artifacts" / name
    corpus.mkdir(parents=True, exist_ok=True)
    artifacts.mkdir(parents=True, exist_ok=True)
    seeds = CORPUS / name
    budget = max(1, int(round(seconds)))
    args = [
        f"-max_total_time={budget}",
        f"-artifact_prefix={artifacts}/",
        "-timeout=20",
        "-rss_limit_mb=3072",
        "-max_len=4096",
        "-print_final_stats=1",
        "-close_fd_mask=1",  # the targets' own stdout is noise
        str(corpus),
        *([str(seeds)] if seeds.is_dir() else []),
    ]
    started = time.monotonic()
    output = ""
    new: list[Path] = []
    deadline = started + seconds
    # libFuzzer stops at the first crash: go on from the grown corpus until the time is up.
    while True:
        left = deadline - time.monotonic()
        args[0] = f"-max_total_time={max(1, int(left))}"
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "tests.fuzz.campaign", "--child", name, "--", *args],
                cwd=ROOT,
                capture_output=True,
                text=True,
                errors="replace",
                timeout=left + 60,
                env=_env(tolerate),
            )
            output += proc.stderr + proc.stdout
        except subprocess.TimeoutExpired as err:
            output += (
                (err.stderr or b"").decode(errors="replace") if isinstance(err.stderr, bytes) else (err.stderr or "")
            )
            break
        found = [p for p in sorted(artifacts.iterdir()) if p.is_file() and p not in new]
        new += found
        if not found or time.monotonic() > deadline - 2:
            break
        for p in found:  # do not find the same crash over and over: keep it out of the corpus
            (corpus / p.name).unlink(missing_ok=True)
    elapsed = time.monotonic() - started
    if log is not None:
        log.write_text(output)
    inputs, coverage = parse_output(output)
    committed: list[Path] = []
    for artifact in new:
        data = artifact.read_bytes()
        dest = CRASHES / name / f"crash-{hashlib.sha1(data).hexdigest()[:16]}"
        dest.parent.mkdir(parents=True, exist_ok=True)
        if not dest.exists():
            dest.write_bytes(data)
            committed.append(dest)
    known = sorted(p for p in (CRASHES / name).glob("*") if p.is_file()) if (CRASHES / name).is_dir() else []
    open_ = len(still_crashing(name, known))
    return Result(
        name, elapsed, inputs, coverage, len(known), open_, committed
    )  # the committed ones include this run's new ones


def write_tables(results: list[Result], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "fuzz.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for r in results:
            writer.writerow(r.row())
    lines = [
        "| target | engine | seconds | inputs | coverage | crashes found | crashes open |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.target} | atheris | {r.seconds:.1f} | {r.inputs} | {r.coverage} | {r.crashes_found} | {r.crashes_open} |"
        )
    lines += [
        "",
        "inputs: libFuzzer's inputs tried (#N); coverage: its `cov:` (Python code of flapmav_env under",
        "atheris.instrument_imports; the Rust extension is not instrumented). crashes found: the committed",
        "regressions in tests/fuzz/crashes/<target>/ (this run's new ones included); open: those that still crash.",
    ]
    (out / "fuzz.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        _child(argv[1], argv[3:] if argv[2:3] == ["--"] else argv[2:])
        return 0
    parser = argparse.ArgumentParser(prog="python -m tests.fuzz.campaign", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, required=True, help="the whole campaign's time, shared by the targets")
    parser.add_argument("--out", type=Path, required=True, help="where fuzz.csv and fuzz.md go")
    parser.add_argument("--targets", default=",".join(TARGET_NAMES), help="comma-separated names (default: all)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="do not tolerate the known issues (targets.KNOWN_ISSUES): to find inputs for them again",
    )
    parser.add_argument(
        "--keep",
        type=Path,
        default=None,
        help="keep the grown corpus and logs in this folder (default: a temporary one, removed)",
    )
    args = parser.parse_args(argv)
    names = [n for n in args.targets.split(",") if n]
    unknown = [n for n in names if n not in TARGET_NAMES]
    if unknown or not names:
        parser.error(f"--targets = {args.targets!r}: each must be one of {', '.join(TARGET_NAMES)}")
    if not args.seconds > 0:
        parser.error(f"--seconds = {args.seconds}: must be > 0")
    per = args.seconds / len(names)
    work = args.keep if args.keep is not None else Path(tempfile.mkdtemp(prefix="flapmav-fuzz-campaign-"))
    results = []
    try:
        for name in names:
            r = run_target(name, per, work, work / f"{name}.log", tolerate=not args.strict)
            results.append(r)
            if not args.quiet:
                extra = "".join(f"\n  new crash: {p.relative_to(ROOT)}" for p in r.new_crashes)
                print(
                    f"{name:15s} {r.seconds:7.1f} s  {r.inputs:9d} inputs  cov {r.coverage:6d}  crashes found {r.crashes_found}  open {r.crashes_open}{extra}",
                    flush=True,
                )
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    write_tables(results, args.out)
    return 1 if any(r.crashes_open for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
