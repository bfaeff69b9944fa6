"""``flapmav thesis``: the thesis's figures beside the model's (:mod:`flapmav_env.study.thesis`),
written as ``thesis_comparison.csv`` and ``thesis_comparison.md``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..study.tables import write_csv, write_versions
from ..study.thesis import COLUMNS, FIGURES, compare, hover_regime, markdown, read_figures
from .common import load_params


def cmd_thesis(args: argparse.Namespace) -> None:
    params = load_params(args.config)
    rows = compare(read_figures(Path(args.figures) if args.figures else FIGURES), params)
    out = Path(args.out)
    write_csv(out / "thesis_comparison.csv", rows, COLUMNS)
    (out / "thesis_comparison.md").write_text(markdown(rows, hover_regime(params)))
    write_versions(out)
    print((out / "thesis_comparison.md").read_text(), end="")
    print(f"wrote {out}/thesis_comparison.csv, .md and versions.json")
