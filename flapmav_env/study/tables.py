"""Writing result tables: one CSV writer for every command that writes one, the name of the
machine a table was measured on, and the versions of the libraries it was made with."""

from __future__ import annotations

import csv
import json
import math
import numbers
import platform
import sys
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

#: The libraries whose arithmetic can reach a result table: import name -> distribution name.
#: A table records those of them that the process that wrote it had loaded.
NUMERIC_LIBRARIES = {
    "numpy": "numpy",
    "scipy": "scipy",
    "control": "control",
    "gymnasium": "gymnasium",
    "torch": "torch",
    "stable_baselines3": "stable-baselines3",
    "ray": "ray",
}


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


def _cpuinfo(key: str) -> str | None:
    """The first ``key`` line of /proc/cpuinfo, where there is one."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(key):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    return _cpuinfo("model name") or platform.processor() or "unknown CPU"


def cpu_vendor() -> str:
    """The CPU's vendor (``GenuineIntel``, ``AuthenticAMD``; from /proc/cpuinfo where there is one)."""
    return _cpuinfo("vendor_id") or platform.machine() or "unknown"


def library_versions(distributions: Iterable[str] | None = None) -> dict[str, str]:
    """The installed versions of ``distributions``, with Python's and flapmav's; by default of
    the :data:`NUMERIC_LIBRARIES` this process has loaded. One that is not installed is absent.

    Two facts of the machine decide a result's last bits as much as a version does, and are
    recorded with them: ``cpu_vendor`` (MKL, inside torch, takes other code paths on AMD than
    on Intel) and, with torch, ``torch_cpu_capability`` (the instruction set torch's kernels
    dispatch to: AVX2, AVX512)."""
    if distributions is None:
        distributions = [d for m, d in NUMERIC_LIBRARIES.items() if m in sys.modules]
    names = list(distributions)
    found = {"python": platform.python_version(), "cpu_vendor": cpu_vendor()}
    for name in ["flapmav", *names]:
        if name in found or name == "torch_cpu_capability":
            continue
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    if "torch" in found and ("torch" in names or "torch_cpu_capability" in names):
        import torch

        found["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    return found


def write_versions(out_dir: Path) -> Path:
    """Records in ``out_dir/versions.json`` what this process's tables in ``out_dir`` were made
    with (:func:`library_versions`), so that a reproduction knows whether to expect them bit
    for bit (``tests/published.py``). Two commands may write one folder (``flapmav sysid`` and
    ``training/design_gains.py``): the file keeps what each recorded."""
    path = Path(out_dir) / "versions.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    recorded = json.loads(path.read_text()) if path.exists() else {}
    recorded.update(library_versions())
    path.write_text(json.dumps(dict(sorted(recorded.items())), indent=1) + "\n")
    return path
