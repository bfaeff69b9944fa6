"""training/design_gains.py: the committed gains (rust/flapmav-core/config/flight.toml) are its design."""

import subprocess
import sys
from pathlib import Path

import pytest


def test_the_committed_gains_are_what_the_design_script_writes():
    pytest.importorskip("control")
    script = Path(__file__).resolve().parents[2] / "training" / "design_gains.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
