"""README.md: its generated blocks are the generated tables (training/update_readme.py --check)."""

import subprocess
import sys
from pathlib import Path


def test_the_readme_tables_are_the_generated_ones():
    script = Path(__file__).resolve().parents[1] / "training" / "update_readme.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
