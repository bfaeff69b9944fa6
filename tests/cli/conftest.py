import subprocess
import sys

import pytest


@pytest.fixture
def cli():
    """``cli(*args, check=True)``: runs ``python -m flapmav_env ARGS`` as a user runs it."""

    def run(*args, check=True):
        r = subprocess.run([sys.executable, "-m", "flapmav_env", *args], capture_output=True, text=True)
        if check:
            assert r.returncode == 0, r.stderr
        return r

    return run
