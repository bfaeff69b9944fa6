"""Convert the pickled VecNormalize statistics of runs trained before flapmav wrote them as
JSON (``vecnormalize.pkl``, ``checkpoints/model_vecnormalize_<steps>_steps.pkl``) into
``.json`` beside them (:mod:`flapmav_env.study.checkpoints`), and remove the pickles.

    python training/convert_vecnormalize.py training/policies/study

Unpickling runs whatever the file says: convert only runs you trust (your own). Every
converted file is read back and compared with the pickle's arrays, bit for bit, before the
pickle is removed.

Requires the ``train`` extra.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np

from flapmav_env.study.checkpoints import read_stats, save_stats, stats_of


def convert(pkl: Path) -> Path:
    """Writes the JSON twin of one pickled VecNormalize, checks it, removes the pickle."""
    out = pkl.with_suffix(".json")
    with pkl.open("rb") as fh:
        norm = pickle.load(fh)  # noqa: S301 - the documented, trusted-input-only purpose of this script
    save_stats(norm, out)
    a, b = stats_of(norm), read_stats(out)
    same = all(np.array_equal(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    if not same:
        out.unlink()
        raise SystemExit(f"{pkl}: the JSON does not read back the same; left the pickle in place")
    pkl.unlink()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("folders", type=Path, nargs="+", help="run folders, or folders holding runs")
    args = parser.parse_args(argv)
    found = sorted(p for f in args.folders for p in f.rglob("*vecnormalize*.pkl"))
    if not found:
        print("no vecnormalize pickles found", file=sys.stderr)
        return 1
    for pkl in found:
        print(f"{pkl} -> {convert(pkl).name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
