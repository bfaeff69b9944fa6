"""The throughput measurement (flapmav_env.benchmark.throughput): its rows, CSV and Markdown
(correctness only, no timing); the picture is the command's."""

import csv
import math

import pytest

from flapmav_env.benchmark.throughput import COLUMNS, accuracy, default_substeps, markdown, pick, run


def test_run_writes_the_csv_and_the_markdown_and_returns_the_rows(tmp_path):
    rows = run(tmp_path, batches=(1, 16), budget=0.01, repeats=1, progress=False)
    with (tmp_path / "throughput.csv").open() as fh:
        written = list(csv.DictReader(fh))
    assert list(written[0]) == list(COLUMNS) and len(written) == len(rows)
    assert {r["implementation"] for r in rows} == {
        "rust-core",
        "python-vec",
        "python-sb3",
        "python-vec-scfm",
        "python-vec-relative",
        "python-vec-randomized",
        "numpy",
    }
    assert all(r["cycles_per_s"] > 0 and r["substeps"] == default_substeps() for r in rows)
    md = (tmp_path / "throughput.md").read_text()
    assert "Each rate is the best of its rounds." in md
    assert "| batch | core, µs per call | make_vec, µs per call | SB3 adapter, µs per call |" in md
    assert "| python-vec-scfm | 2 | 16 |" in md or "| python-vec-scfm | 1 | 16 |" in md
    assert not (tmp_path / "throughput.png").exists()  # drawn by the command, not here


def test_run_refuses_a_bad_budget_or_repeats(tmp_path):
    with pytest.raises(ValueError, match="budget = 0.0 is outside"):
        run(tmp_path, budget=0.0)
    with pytest.raises(ValueError, match="repeats = 0 is outside"):
        run(tmp_path, repeats=0)


def test_the_error_falls_with_more_substeps():
    coarse, fine = accuracy(80), accuracy(200)
    assert all(math.isfinite(e) for e in coarse + fine)
    assert max(fine[:2]) < max(coarse[:2]) < 1e-4


def test_pick_and_the_markdown_tables():
    def row(impl, threads, batch, substeps, rate):
        return {
            "implementation": impl,
            "threads": threads,
            "batch": batch,
            "substeps": substeps,
            "cycles_per_s": rate,
            "sim_s_per_s": rate * 0.04,
            "lift_rel_error": 1e-7,
            "thrust_rel_error": 2e-7,
            "stroke_power_rel_error": 1e-5,
            "build": "portable",
            "cpu": "CPU (2 cores)",
            "versions": "v",
        }

    rows = [
        row("rust-core", 1, 1024, 160, 5e4),
        row("rust-core", 2, 1024, 160, 1e5),
        row("numpy", 1, 1024, 160, 2e3),
        row("python-vec", 2, 1, 160, 2e4),
    ]
    assert pick(rows, "rust-core", threads=2) == [rows[1]]
    md = markdown(rows, {1: 100.0, 2: 200.0}, 160)
    assert "| 1024 | 160 | 25.0x | 50.0x |" in md
    assert "| 100,000 at 160 substeps (error 2.0e-07) | yes |" in md
    assert "| 50.0 µs at 160 substeps | yes |" in md
    assert "stroke-power errors all ≤ 1e-05 | 100,000 at 160 substeps | **no** |" in md
    rows[1]["stroke_power_rel_error"] = 2e-5  # no row is accurate enough: no such line
    assert "stroke-power errors all" not in markdown(rows, {1: 100.0, 2: 200.0}, 160)
