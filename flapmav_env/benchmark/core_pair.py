"""The Rust core of a git revision against this tree's, under this tree's Python
(``flapmav bench-core --base REV``): whether a change to the core made the environments
slower or faster, measured in one run, the two builds taking turns.

:func:`build_base` copies this tree's ``flapmav_env`` package into a work folder and builds
the revision's extension module (``rust/`` and the workspace's ``Cargo.toml`` and
``Cargo.lock`` at that revision, ``cargo build --release``) into it, so the two sides differ
in the core alone. The revision's bindings must offer what this tree's Python calls; where
they do not, the side's process fails and its error is raised.

:func:`run` then measures, in rounds whose sides alternate (base first in even rounds, this
tree first in odd ones), each side in a fresh Python process:

- the environments' own throughput (vehicle stroke cycles per second):
  :func:`~flapmav_env.benchmark.throughput.rust_core` at every batch of :data:`BATCHES` on
  one thread and on all cores, and ``gymnasium.make_vec(...).step`` and the SB3 adapter
  (:func:`~flapmav_env.benchmark.throughput.python_vec`) at the same batches on all cores;
- with a training config, SB3 PPO at every library default (torch's and the environment's
  own thread counts; :func:`~flapmav_env.benchmark.ppo_profile.profile`) in a process of
  its own: steps per second.

Each case's rate on a side is its best round (a neighbour's burst on a shared VM slows a
round, never speeds it up), and the median of the rounds' head-over-base ratios is given
beside the ratio of the bests.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
from pathlib import Path
from typing import Any

#: The batches of the environments' cases: the sizes at which the pool splits the work.
BATCHES = (256, 1024, 4096)
#: Seconds per case and round.
CASE_S = 0.4
#: Rounds (each measures every case on both sides).
ROUNDS = 12
#: The columns of ``core_pair.csv``: a row per round, side and case.
COLUMNS = ("round", "side", "case", "implementation", "threads", "batch", "rate", "unit", "base", "cpu")

#: Run in a fresh interpreter on one side: the environments' cases (JSON on stdin), their
#: rates as JSON on stdout.
_ENV_CHILD = """
import json, sys
from flapmav_env.benchmark.throughput import default_substeps, python_vec, rust_core
a = json.load(sys.stdin)
rates = {}
for impl, threads, batch in a["cases"]:
    if impl == "rust-core":
        meter = rust_core(batch, threads, default_substeps())
    else:
        meter = python_vec(batch, impl)
    meter(a["seconds"] / 4)
    rates[f"{impl}/{threads}/{batch}"] = meter(a["seconds"])
sys.stdout.write(json.dumps(rates))
"""

#: Run in a fresh interpreter on one side: PPO at every library default.
_PPO_CHILD = """
import json, sys
from flapmav_env.benchmark.ppo_profile import profile
a = json.load(sys.stdin)
row = profile(a["cfg"], int(a["cfg"]["num_envs"]), a["rollouts"], torch_threads=None, env_threads=None)
sys.stdout.write(json.dumps(row))
"""


def repo_root() -> Path:
    """The tree this package was imported from (the folder that holds ``flapmav_env``)."""
    return Path(__file__).resolve().parents[2]


def build_base(rev: str, work: Path, root: Path | None = None, progress: bool = True) -> Path:
    """Builds the core at ``rev`` under a copy of this tree's Python in ``work/base``; returns
    the folder to put on ``PYTHONPATH``. Raises ValueError for a revision git does not know
    and RuntimeError when the build fails."""
    root = repo_root() if root is None else root
    known = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
        capture_output=True,
        text=True,
        check=False,
    )
    if known.returncode != 0:
        raise ValueError(f"base = {rev!r} is not a commit of {root}")
    src, tree = work / "src", work / "base"
    src.mkdir(parents=True, exist_ok=True)
    archive = work / "base.tar"
    subprocess.run(
        [
            "git",
            "-C",
            str(root),
            "archive",
            "--format=tar",
            "-o",
            str(archive),
            rev,
            "rust",
            "Cargo.toml",
            "Cargo.lock",
        ],
        check=True,
    )
    with tarfile.open(archive) as tar:
        tar.extractall(src, filter="data")
    if progress:
        print(f"building the core at {rev} (cargo build --release, a few minutes)", file=sys.stderr)
    env = dict(os.environ, PYO3_PYTHON=sys.executable, CARGO_TARGET_DIR=str(work / "target"))
    out = subprocess.run(
        ["cargo", "build", "--release", "--quiet", "-p", "flapmav-py", "--manifest-path", str(src / "Cargo.toml")],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise RuntimeError(f"building the core at {rev} failed:\n{out.stderr[-3000:]}")
    shutil.copytree(
        root / "flapmav_env", tree / "flapmav_env", ignore=shutil.ignore_patterns("__pycache__", "_core*.so")
    )
    shutil.copy2(work / "target" / "release" / "lib_core.so", tree / "flapmav_env" / "_core.abi3.so")
    return tree


def _child(code: str, arg: dict[str, Any], path: Path) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(path))
    out = subprocess.run(
        [sys.executable, "-c", code],
        input=json.dumps(arg),
        capture_output=True,
        text=True,
        check=False,
        env=env,
        cwd=path,
    )
    if out.returncode != 0:
        raise RuntimeError(f"the measuring process under {path} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    result: dict[str, Any] = json.loads(out.stdout)
    return result


def env_cases(batches: tuple[int, ...] = BATCHES, sb3: bool = True) -> list[tuple[str, int, int]]:
    """The environments' cases: (implementation, threads, batch)."""
    cores = os.cpu_count() or 1
    cases = [("rust-core", t, b) for t in sorted({1, cores}) for b in batches]
    cases += [("python-vec", cores, b) for b in batches]
    if sb3:
        cases += [("python-sb3", cores, b) for b in batches]
    return cases


def run(
    base: str,
    base_path: Path,
    *,
    cfg: dict[str, Any] | None = None,
    batches: tuple[int, ...] = BATCHES,
    rounds: int = ROUNDS,
    seconds: float = CASE_S,
    rollouts: int = 3,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """The paired measurement (see the module's doc): a row per round, side and case
    (:data:`COLUMNS`); ``base_path`` is what :func:`build_base` returned."""
    from tqdm import tqdm

    from .throughput import cpu_name, sb3_available

    if rounds < 1:
        raise ValueError(f"rounds = {rounds} is outside the allowed range [1, inf)")
    if not seconds > 0:
        raise ValueError(f"seconds = {seconds} is outside the allowed range (0, inf)")
    cases = env_cases(batches, sb3_available())
    sides = {"base": base_path, "head": repo_root()}
    cpu, rows = cpu_name(), []
    steps = rounds * 2 * (2 if cfg is not None else 1)
    with tqdm(total=steps, desc="core pair", unit="run", disable=not progress) as bar:
        for r in range(rounds):
            order = ("base", "head") if r % 2 == 0 else ("head", "base")
            for side in order:
                rates = _child(_ENV_CHILD, {"cases": cases, "seconds": seconds}, sides[side])
                for impl, threads, batch in cases:
                    rows.append(
                        dict(
                            round=r,
                            side=side,
                            case=f"{impl}/{threads}/{batch}",
                            implementation=impl,
                            threads=threads,
                            batch=batch,
                            rate=rates[f"{impl}/{threads}/{batch}"],
                            unit="cycles/s",
                            base=base,
                            cpu=cpu,
                        )
                    )
                bar.update()
                if cfg is not None:
                    ppo = _child(_PPO_CHILD, {"cfg": cfg, "rollouts": rollouts}, sides[side])
                    rows.append(
                        dict(
                            round=r,
                            side=side,
                            case="ppo-defaults",
                            implementation=f"sb3-ppo {cfg['env_id']}",
                            threads="default",
                            batch=int(cfg["num_envs"]),
                            rate=ppo["steps_per_s"],
                            unit="steps/s",
                            base=base,
                            cpu=cpu,
                        )
                    )
                    bar.update()
    return rows


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per case: each side's best rate, the ratio of the bests (head over base) and the
    median of the rounds' ratios."""
    cases: dict[str, dict[str, Any]] = {}
    for r in rows:
        c = cases.setdefault(r["case"], {"row": r, "base": {}, "head": {}})
        c[r["side"]][r["round"]] = r["rate"]
    out = []
    for c in cases.values():
        paired = [c["head"][k] / c["base"][k] for k in c["base"] if k in c["head"] and c["base"][k] > 0]
        best_base, best_head = max(c["base"].values()), max(c["head"].values())
        out.append(
            {
                **{k: c["row"][k] for k in ("case", "implementation", "threads", "batch", "unit")},
                "base": best_base,
                "head": best_head,
                "ratio": best_head / best_base,
                "median_ratio": statistics.median(paired),
                "rounds": len(paired),
            }
        )
    return out


#: The time-to-policy issue's bound: the environments' own throughput at batch >= 256 must
#: not fall by more than this fraction.
TARGET_DROP = 0.05


def markdown(rows: list[dict[str, Any]], target_drop: float = TARGET_DROP) -> str:
    """The pair as Markdown, with the target on the environments' throughput."""
    s = summary(rows)
    first = rows[0]
    lines = [
        f"The core at `{first['base']}` (base) against this tree's (head), under the same Python; "
        f"{first['cpu']}, {max(r['round'] for r in rows) + 1} rounds whose sides take turns, each side in a fresh "
        "process; a side's rate is its best round.",
        "",
        "| case | threads | batch | base | head | head / base (bests) | head / base (median of the rounds) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for c in s:
        lines.append(
            f"| {c['implementation']} | {c['threads']} | {c['batch']} | {c['base']:,.0f} {c['unit']} "
            f"| {c['head']:,.0f} {c['unit']} | {c['ratio']:.3f} | {c['median_ratio']:.3f} |"
        )
    envs = [c for c in s if c["unit"] == "cycles/s" and c["batch"] >= 256]
    lines += ["", "| target | measured | met |", "|---|---|---|"]
    if envs:
        worst = min(envs, key=lambda c: c["ratio"])
        met = "yes" if worst["ratio"] >= 1 - target_drop else "**no**"
        lines.append(
            f"| the environments' own throughput at batch ≥ 256 falls by no more than {target_drop:.0%} "
            f"(ratio of the bests) | worst {worst['ratio']:.3f} ({worst['implementation']}, {worst['threads']} "
            f"thread(s), batch {worst['batch']}) | {met} |"
        )
    return "\n".join(lines) + "\n"
