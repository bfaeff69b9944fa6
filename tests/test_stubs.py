"""The typed stubs of the extension match it (mypy.stubtest)."""

import subprocess
import sys


def test_stubs_match_the_extension():
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "flapmav_env._core"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
