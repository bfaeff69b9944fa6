"""The Reliability section's tables, from what ``make fuzz`` wrote:

    python -m tests.fuzz.summary --dir training/results/reliability

reads ``fuzz.csv`` (the atheris campaign, :mod:`tests.fuzz.campaign`), ``fuzz_rust.csv``
(the Rust harness, ``rust/flapmav-core/tests/fuzz.rs``) and ``property_examples.csv`` (the
property tests' fuzz profile, ``tests/property``) and writes ``fuzz_summary.md``: per fuzz
target the inputs tried, the coverage and the crashes (found and fixed: the inputs kept as
regressions; open: those that still crash), and per entry point the property-test
examples run.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        raise SystemExit(f"{path}: missing; run make fuzz first")
    with path.open() as fh:
        return list(csv.DictReader(fh))


def summary(folder: Path) -> str:
    """The Markdown of ``fuzz_summary.md``."""
    fuzz = _rows(folder / "fuzz.csv") + _rows(folder / "fuzz_rust.csv")
    lines = [
        "| fuzz target | engine | seconds | inputs tried | coverage | crashes found and fixed | crashes open |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in fuzz:
        found, still = int(r["crashes_found"]), int(r["crashes_open"])
        cov = r["coverage"] or "—"
        lines.append(
            f"| {r['target']} | {r['engine']} | {float(r['seconds']):.0f} | {int(r['inputs']):,} | {cov} | {found - still} | {still} |"
        )
    total = sum(int(r["inputs"]) for r in fuzz)
    lines += [
        "",
        f"{total:,} inputs in all. Coverage is libFuzzer's count of the instrumented Python code's edges (atheris); the Rust "
        "extension is not instrumented, and the Rust harness's mutator has no coverage feedback on the stable toolchain (—).",
        "",
        "| entry point | property tests | examples run | failures |",
        "|---|---:|---:|---:|",
    ]
    by = defaultdict(lambda: [0, 0, 0])
    for r in _rows(folder / "property_examples.csv"):
        e = by[r["entry_point"]]
        e[0] += 1
        e[1] += int(r["examples"])
        e[2] += int(r["failures"])
    for entry, (tests, examples, failures) in sorted(by.items()):
        lines.append(f"| {entry} | {tests} | {examples:,} | {failures} |")
    lines.append(
        f"| all | {sum(v[0] for v in by.values())} | {sum(v[1] for v in by.values()):,} | {sum(v[2] for v in by.values())} |"
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dir", type=Path, default=ROOT / "training" / "results" / "reliability")
    args = parser.parse_args(argv)
    text = summary(args.dir)
    (args.dir / "fuzz_summary.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
