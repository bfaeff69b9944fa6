"""training/plot_learning.py: the learning curves and training table of the published policies."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_published_training_table_is_what_the_script_writes(tmp_path):
    policies = ROOT / "training" / "policies"
    out = tmp_path / "learning_curves.png"
    r = subprocess.run(
        [sys.executable, str(ROOT / "training" / "plot_learning.py"), str(policies / "hover"), str(policies / "takeoff_descent"),
         "--out", str(out)],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    published = ROOT / "training" / "results" / "evaluation" / "training.md"
    assert (tmp_path / "training.md").read_text() == published.read_text()
