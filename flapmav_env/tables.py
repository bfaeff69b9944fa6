"""Writing result tables: one CSV writer for every command that writes one, and the name of
the machine a table was measured on."""

from __future__ import annotations

import csv
import math
import numbers
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    """Writes ``rows`` under the header ``columns``: floats with 6 significant digits, None as
    an empty cell. A non-finite number is refused: no NaN reaches a result table."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            cells = {}
            for k in columns:
                v = r[k]
                if isinstance(v, numbers.Real) and not isinstance(v, numbers.Integral) and not math.isfinite(v):
                    # any real: a NumPy float32 is not a float, and its NaN was written as "nan"
                    raise ValueError(f"{path.name}: {k} = {v} is not finite (row {r})")
                if isinstance(v, float):
                    v = f"{v:.6g}"
                cells[k] = "" if v is None else v
            w.writerow(cells)
    return path


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"
