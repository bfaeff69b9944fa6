"""Comparing a table made now with the committed one that the docs show.

Each committed results folder holds ``versions.json``: the libraries its tables were made with
(:func:`flapmav_env.study.tables.write_versions`). Where the installed versions are those, a
reproduction must give the published text bit for bit. Where they are not (``make
test-latest``, or a lock refreshed before its results), it must give the same text around the
numbers and every number within the tolerance of its column; the test then says so with a
:class:`ToleranceWarning`. A real change of result still fails.

A number is compared as printed: a, b agree when ``|a - b| <= rtol * scale + u``. The scale is
``max(|a|, |b|)``, or for a spread (``energy_std_J``) the published value of the quantity it
spreads (``energy_J`` of the same row). u is one unit in the last printed place of the finer of
the two (rounding to the printed places moves each by at most u/2; a CSV cell prints 6
significant digits without trailing zeros, so the finer one is the resolution). A whole number
(a count, a seed, a rate of 0 or 1) has no such allowance: ``0 %`` against ``4 %`` fails at
any tolerance below 1.

The tolerances are measured, not chosen (``python -m tests.published MADE PUBLISHED``). A
learned policy's actions change in their last bits with torch's kernels, and closed-loop
tracking amplifies that; energy barely notices. The kernels change with torch's release, and
more with the CPU (``cpu_vendor``, ``torch_cpu_capability`` in ``versions.json``):
- the study's tables as first published (an Intel Xeon, AVX512) against ``make evaluation``
  under the same lock on an AMD EPYC (AVX2): energies moved by at most 4.9e-4 of their value,
  one run's RMS error by 5.9 %, the aggregates' over seeds by 1.8 %;
- torch 2.15.0 against 2.16.0 on the same AMD EPYC: energies by 1.3e-5, RMS errors by 0.25 %.
The tolerances leave about twice the larger room.
"""

from __future__ import annotations

import csv
import io
import json
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from flapmav_env.study.tables import library_versions


@dataclass(frozen=True)
class Tolerance:
    """How far a remade number may move: ``rtol`` of its own size, or of column ``of``'s
    published value in the same row (for a spread, whose own size says nothing)."""

    rtol: float
    of: str | None = None


#: A column's tolerance, from its header.
Rules = Callable[[str], Tolerance]

#: Learned policies' energies and powers (and the savings and intervals made of them).
RTOL_ENERGY = 1e-3
#: Learned policies' tracking errors (RMS and maximum, per run and aggregated).
RTOL_TRACKING = 0.1


def learned(column: str) -> Tolerance:
    """The tolerances of the tables that score learned policies (``flapmav evaluate``)."""
    c = column.lower()
    if "std" in c:  # the spread of a run's energies over its evaluation seeds
        return Tolerance(RTOL_ENERGY, of="energy_J")
    if "error" in c or "rms" in c:
        return Tolerance(RTOL_TRACKING)
    return Tolerance(RTOL_ENERGY)


def physics(column: str) -> Tolerance:
    """The physics and the hand-tuned controllers: the Rust core and numpy, no learned policy."""
    return Tolerance(1e-6)


# A number as the tables print it: an optional sign, digits with or without thousands
# separators, an optional fraction and exponent; not a part of a word ("w2", "v4", "seed0").
_NUMBER = re.compile(r"(?<![\w.])[-+−]?(?:\d{1,3}(?:,\d{3})+(?![\d,])|\d+)(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w])")


class ToleranceWarning(UserWarning):
    """A published table was compared within its tolerances, not bit for bit."""


def recorded_versions(folder: Path) -> dict[str, str]:
    """What the tables in ``folder`` were made with (its ``versions.json``)."""
    path = folder / "versions.json"
    if not path.exists():
        raise AssertionError(f"{path} is missing: the command that writes {folder.name}/ records it")
    return json.loads(path.read_text())


def version_mismatches(folder: Path) -> list[str]:
    """The recorded versions that the installed ones differ from, as ``name recorded -> installed``."""
    recorded = recorded_versions(folder)
    installed = library_versions(recorded)
    return [f"{k} {v} -> {installed.get(k, 'not installed')}" for k, v in recorded.items() if installed.get(k) != v]


def _unit(text: str) -> float:
    """One unit in the last printed place of the number ``text``; 0 for a whole number."""
    mantissa, _, exponent = text.replace(",", "").lower().partition("e")
    if "." not in mantissa and not exponent:
        return 0.0
    places = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (int(exponent or 0) - places)


def _value(text: str) -> float:
    return float(text.replace(",", "").replace("−", "-"))


# A cell of a table: (made, published, its column's header, the published row by header).
_Cell = tuple[str, str, str, dict[str, str]]


def _csv_cells(made: str, published: str) -> Iterator[_Cell | str]:
    a_rows, b_rows = list(csv.reader(io.StringIO(made))), list(csv.reader(io.StringIO(published)))
    if not b_rows or a_rows[:1] != b_rows[:1] or len(a_rows) != len(b_rows):
        yield f"the header or the number of rows differs ({len(a_rows)} made, {len(b_rows)} published)"
        return
    header = b_rows[0]
    for a, b in zip(a_rows[1:], b_rows[1:]):
        if len(a) != len(b):
            yield f"a row has {len(a)} cells made and {len(b)} published: {b[:3]}"
            continue
        row = dict(zip(header, b))
        yield from ((x, y, col, row) for x, y, col in zip(a, b, header))


def _markdown_cells(made: str, published: str) -> Iterator[_Cell | str]:
    a_lines, b_lines = made.splitlines(), published.splitlines()
    if len(a_lines) != len(b_lines):
        yield f"{len(a_lines)} lines made against {len(b_lines)} published"
        return
    header: list[str] = []
    for a, b in zip(a_lines, b_lines):
        if not b.startswith("|"):
            header = []
            yield a, b, "", {}
            continue
        a_cells, b_cells = a.strip().strip("|").split("|"), b.strip().strip("|").split("|")
        if len(a_cells) != len(b_cells):
            yield f"a row has {len(a_cells)} cells made and {len(b_cells)} published: {b[:60]!r}"
            continue
        header = header or [c.strip() for c in b_cells]
        row = dict(zip(header, b_cells))
        yield from ((x, y, col, row) for x, y, col in zip(a_cells, b_cells, header))


def differences(made: str, published: str, rules: Rules, csv_file: bool = False) -> list[str]:
    """Where ``made`` differs from ``published`` beyond the tolerances of ``rules`` (module
    doc): the text around the numbers must be the same, and every number must agree. Empty
    when they agree."""
    found = []
    for cell in (_csv_cells if csv_file else _markdown_cells)(made, published):
        if isinstance(cell, str):
            found.append(cell)
            continue
        a_cell, b_cell, column, row = cell
        a_nums, b_nums = _NUMBER.findall(a_cell), _NUMBER.findall(b_cell)
        if _NUMBER.sub("#", a_cell) != _NUMBER.sub("#", b_cell) or len(a_nums) != len(b_nums):
            found.append(f"text differs: {a_cell.strip()[:120]!r} against {b_cell.strip()[:120]!r}")
            continue
        tol = rules(column)
        for x, y in zip(a_nums, b_nums):
            a, b = _value(x), _value(y)
            scale = abs(_value(row[tol.of])) if tol.of is not None and tol.of in row else max(abs(a), abs(b))
            if abs(a - b) > tol.rtol * scale + min(_unit(x), _unit(y)):
                where = f"{column}: " if column else ""
                found.append(
                    f"{where}{x} made against {y} published (rtol {tol.rtol:g}{' of ' + tol.of if tol.of else ''})"
                )
    return found


def assert_reproduces(made: str, published: Path, rules: Rules) -> None:
    """``made`` is the table ``published`` (a committed file): bit for bit where the installed
    libraries are those its folder's ``versions.json`` records, else within the tolerances of
    ``rules``, with a :class:`ToleranceWarning` that says which versions differ."""
    published_text = published.read_text()
    mismatches = version_mismatches(published.parent)
    if not mismatches:
        assert made == published_text, f"{published.name} differs from the published table, made with the same versions"
        return
    found = differences(made, published_text, rules, csv_file=published.suffix == ".csv")
    assert not found, f"{published.name}: {len(found)} numbers moved past their tolerance: " + "; ".join(found[:5])
    warnings.warn(
        ToleranceWarning(
            f"{published.name} compared within its tolerances ({rules.__name__}), not bit for bit: {', '.join(mismatches)}"
        ),
        stacklevel=2,
    )


def largest_moves(made: Path, published: Path) -> dict[str, dict[str, float]]:
    """Per CSV file of ``published`` (a folder), per column, the largest relative move of a
    number in ``made`` (a folder of the same files, made again): what the tolerances above
    were measured with."""
    moves: dict[str, dict[str, float]] = {}
    for path in sorted(published.glob("*.csv")):
        got = moves.setdefault(path.name, {})
        for cell in _csv_cells((made / path.name).read_text(), path.read_text()):
            if isinstance(cell, str):
                raise AssertionError(f"{path.name}: {cell}")
            x, y, column, _ = cell
            for a, b in zip(map(_value, _NUMBER.findall(x)), map(_value, _NUMBER.findall(y))):
                if max(abs(a), abs(b)) > 0:
                    got[column] = max(got.get(column, 0.0), abs(a - b) / max(abs(a), abs(b)))
    return moves


if __name__ == "__main__":
    # python -m tests.published MADE PUBLISHED: e.g. flapmav evaluate --policy training/policies/study
    # --out /tmp/eval under other versions, then MADE = /tmp/eval, PUBLISHED = training/results/evaluation.
    import sys

    for name, columns in largest_moves(Path(sys.argv[1]), Path(sys.argv[2])).items():
        print(name + ": " + ", ".join(f"{c} {m:.2g}" for c, m in columns.items() if m > 0))
