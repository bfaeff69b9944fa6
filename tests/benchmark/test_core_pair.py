"""The core pair (flapmav_env.benchmark.core_pair): the build of a revision's core, the
alternating rounds and the table (correctness only, no timing)."""

import subprocess
import sys

import pytest

from flapmav_env.benchmark.core_pair import COLUMNS, build_base, env_cases, markdown, repo_root, run, summary


def _row(r, side, case, rate, batch=256, unit="cycles/s"):
    return dict(
        round=r,
        side=side,
        case=case,
        implementation=case.split("/")[0],
        threads=2,
        batch=batch,
        rate=rate,
        unit=unit,
        base="abc123",
        cpu="test CPU",
    )


def test_summary_takes_each_sides_best_and_the_median_of_paired_ratios():
    rows = [
        _row(0, "base", "rust-core/2/256", 100.0),
        _row(0, "head", "rust-core/2/256", 90.0),
        _row(1, "head", "rust-core/2/256", 120.0),
        _row(1, "base", "rust-core/2/256", 80.0),
        _row(2, "base", "rust-core/2/256", 110.0),
        _row(2, "head", "rust-core/2/256", 99.0),
    ]
    (s,) = summary(rows)
    assert s["base"] == 110.0 and s["head"] == 120.0
    assert s["ratio"] == pytest.approx(120 / 110)
    assert s["median_ratio"] == pytest.approx(0.9) and s["rounds"] == 3


def test_markdown_checks_the_drop_at_batch_256_and_more_only():
    rows = [
        _row(0, "base", "rust-core/2/256", 100.0),
        _row(0, "head", "rust-core/2/256", 96.0),
        _row(0, "base", "rust-core/2/16", 100.0, batch=16),
        _row(0, "head", "rust-core/2/16", 50.0, batch=16),
    ]
    md = markdown(rows, target_drop=0.05)
    assert "worst 0.960 (rust-core, 2 thread(s), batch 256) | yes |" in md
    rows[1]["rate"] = 94.0
    assert "worst 0.940 (rust-core, 2 thread(s), batch 256) | **no** |" in markdown(rows, target_drop=0.05)
    assert "`abc123`" in md


def test_build_base_refuses_a_revision_git_does_not_know(tmp_path):
    with pytest.raises(ValueError, match=r"base = 'no-such-revision' is not a commit of"):
        build_base("no-such-revision", tmp_path, progress=False)


def test_run_alternates_the_sides_and_measures_every_case(tmp_path):
    # Both sides on this tree: the structure, not the speed, is under test.
    rows = run("HEAD", repo_root(), batches=(16,), rounds=2, seconds=0.01, progress=False)
    cases = env_cases((16,))
    assert len(rows) == 2 * 2 * len(cases)
    assert all(tuple(r) == COLUMNS for r in rows)
    sides = [r["side"] for r in rows[:: len(cases)]]
    assert sides == ["base", "head", "head", "base"]
    assert {r["case"] for r in rows} == {f"{i}/{t}/{b}" for i, t, b in cases}
    assert all(r["rate"] > 0 for r in rows)
    with pytest.raises(ValueError, match=r"rounds = 0 is outside the allowed range \[1, inf\)"):
        run("HEAD", repo_root(), rounds=0)


def test_the_base_is_this_trees_python_over_the_revisions_core(tmp_path):
    tree = build_base("HEAD", tmp_path, progress=False)
    code = "import flapmav_env, flapmav_env._core as c; print(flapmav_env.__file__); print(c.trim().k_op)"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env={"PYTHONPATH": str(tree)}, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    where, k_op = out.stdout.split()
    assert where == str(tree / "flapmav_env" / "__init__.py")
    import flapmav_env._core as core

    assert float(k_op) == core.trim().k_op
