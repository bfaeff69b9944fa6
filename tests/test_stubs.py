"""The typed stubs of the extension match it (mypy.stubtest)."""

import subprocess
import sys


def test_stubs_match_the_extension():
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "flapmav_env._core"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_package_type_checks():
    r = subprocess.run([sys.executable, "-m", "mypy", "--ignore-missing-imports", "flapmav_env"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
