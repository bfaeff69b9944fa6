"""training/evaluate.py: the ``flapmav evaluate`` command under another name."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_script_is_flapmav_evaluate():
    script = subprocess.run(
        [sys.executable, str(ROOT / "training" / "evaluate.py"), "--help"], capture_output=True, text=True
    )
    command = subprocess.run(
        [sys.executable, "-m", "flapmav_env", "evaluate", "--help"], capture_output=True, text=True
    )
    assert script.returncode == 0 and command.returncode == 0, script.stderr
    assert (
        script.stdout.split("\n", 1)[1] == command.stdout.split("\n", 1)[1]
    )  # the same flags (the usage line names the program)
