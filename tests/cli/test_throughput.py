"""``flapmav bench-throughput`` (flapmav_env.cli.throughput), run as a user runs it (correctness only, no timing)."""

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

import flapmav_env as fm
from flapmav_env.benchmark.throughput import COLUMNS


def test_bench_throughput_writes_its_csv(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "flapmav_env",
            "bench-throughput",
            "--out",
            str(tmp_path),
            "--budget",
            "0.01",
            "--repeats",
            "2",
            "--max-batch",
            "16",
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    with (tmp_path / "throughput.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert set(COLUMNS) <= set(rows[0])
    assert {row["implementation"] for row in rows} == {
        "rust-core",
        "python-vec",
        "python-sb3",
        "python-vec-scfm",
        "python-vec-relative",
        "python-vec-randomized",
        "numpy",
    }
    for row in rows:
        assert float(row["cycles_per_s"]) > 0 and math.isfinite(float(row["lift_rel_error"]))
    default = [row for row in rows if row["substeps"] == str(fm.Params().substeps_per_cycle)]
    assert all(float(row["lift_rel_error"]) < 1e-4 for row in default)
    assert (tmp_path / "throughput.png").stat().st_size > 0
    md = (tmp_path / "throughput.md").read_text()
    assert "at batch 1 through Python" in md and "FMA peak" in md


def test_bench_throughput_refuses_bad_flags(tmp_path):
    for args, needle in (
        (["--max-batch", "0"], "--max-batch = 0 is below the smallest batch, 1"),
        (["--repeats", "0"], "--repeats = 0 is outside the allowed range [1, inf)"),
        (["--budget", "0"], "--budget = 0.0 is outside the allowed range (0, inf) s"),
    ):
        r = subprocess.run(
            [sys.executable, "-m", "flapmav_env", "bench-throughput", "--out", str(tmp_path), *args],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr
    assert not (tmp_path / "throughput.csv").exists()


def test_bench_throughput_refuses_no_rounds_of_the_ppo_defaults(tmp_path):
    pytest.importorskip("stable_baselines3")
    config = Path(__file__).resolve().parents[2] / "training" / "configs" / "hover.toml"
    r = subprocess.run(
        [sys.executable, "-m", "flapmav_env", "bench-throughput", "--out", str(tmp_path)]
        + ["--ppo-config", str(config), "--ppo-rounds", "0"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "--ppo-rounds = 0 is outside the allowed range [1, inf)" in r.stderr, r.stderr
    assert not (tmp_path / "throughput.csv").exists()


def test_bench_core_refuses_bad_flags_before_it_builds(tmp_path):
    for args, needle in (
        (["--base", "HEAD", "--rounds", "0"], "--rounds = 0 is outside the allowed range [1, inf)"),
        (["--base", "HEAD", "--seconds", "0"], "--seconds = 0.0 is outside the allowed range (0, inf) s"),
        (["--base", "no-such-revision"], "--base: base = 'no-such-revision' is not a commit of"),
    ):
        r = subprocess.run(
            [sys.executable, "-m", "flapmav_env", "bench-core", "--out", str(tmp_path), "--quiet", *args],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr
    assert not (tmp_path / "core_pair.csv").exists()
