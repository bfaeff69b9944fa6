"""training/plot_learning.py: the learning curves and training table of the published study,
and the curve of a group of seeds."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "training"))
import plot_learning  # noqa: E402


@pytest.mark.parametrize("policies, results", [("study", "evaluation"), ("trainers", "trainers")])
def test_the_published_training_table_is_what_the_script_writes(tmp_path, policies, results):
    # The study (SB3) and SB3 against RLlib (make trainers), whose RLlib logs have SB3's columns.
    out = tmp_path / "learning_curves.png"
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "plot_learning.py"),
            str(ROOT / "training" / "policies" / policies),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    published = ROOT / "training" / "results" / results / "training.md"
    assert (tmp_path / "training.md").read_text() == published.read_text()


def test_a_group_curve_is_the_mean_of_its_runs_on_common_steps_with_a_band_around_it():
    runs = [([0.0, 100.0], [0.0, 10.0]), ([0.0, 50.0, 80.0], [2.0, 7.0, 12.0])]
    c = plot_learning.group_curve("g", runs)
    assert c.steps[0] == 0.0 and c.steps[-1] == 80.0 and len(c.steps) == plot_learning.POINTS and c.seeds == 2
    assert c.mean[0] == pytest.approx(1.0) and c.mean[-1] == pytest.approx((8.0 + 12.0) / 2)
    assert all(lo <= m <= hi for lo, m, hi in zip(c.low, c.mean, c.high))
    assert c.low[0] == pytest.approx(0.0) and c.high[0] == pytest.approx(2.0)
