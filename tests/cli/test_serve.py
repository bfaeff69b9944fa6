"""``flapmav serve`` as a user runs it: it reports its address when ready, logs one line per
world created or destroyed, shuts down cleanly on SIGINT and SIGTERM (exit status 0, every
world destroyed), and refuses an address off the loopback without --allow-remote, and bad
limits, by name. Each server listens on 127.0.0.1 and is stopped by the test, by its id."""

import signal
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")

from flapmav_env.serving.remote import RemoteVectorEnv  # noqa: E402
from tests.servers import HOVER  # noqa: E402


def start(*args):
    p = subprocess.Popen(
        [sys.executable, "-m", "flapmav_env", "serve", "--address", "127.0.0.1:0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    line = p.stdout.readline()
    assert "flapmav serve: ready on 127.0.0.1:" in line, (line, p.stderr.read() if p.poll() is not None else "")
    return p, line.split("ready on ", 1)[1].split()[0]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serve_reports_logs_and_stops_cleanly(sig):
    p, address = start()
    try:
        venv = RemoteVectorEnv(address, HOVER, 3)
        venv.reset(seed=0)
        venv.step(np.zeros((3, 5), np.float32))
        p.send_signal(sig)  # with the world still open
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10)
    assert p.returncode == 0, err
    assert "stopped (1 world(s) destroyed)" in out
    created = [line for line in err.splitlines() if "created world" in line]
    destroyed = [line for line in err.splitlines() if "destroyed world" in line]
    assert len(created) == 1 and len(destroyed) == 1 and f"{HOVER}, 3 vehicles" in created[0]


def test_serve_with_a_token_file_requires_it(tmp_path):
    token = tmp_path / "token"
    token.write_text("a-token-of-enough-length\n")
    p, address = start("--token-file", str(token))
    try:
        with pytest.raises(ConnectionError, match="UNAUTHENTICATED"):
            RemoteVectorEnv(address, HOVER, 1)
        venv = RemoteVectorEnv(address, HOVER, 1, token="a-token-of-enough-length")
        venv.reset(seed=0)
        venv.close()
    finally:
        p.terminate()
        p.communicate(timeout=30)
    assert p.returncode == 0


@pytest.mark.parametrize(
    "args, words",
    [
        (["--address", "0.0.0.0:0"], "needs allow_remote (--allow-remote)"),
        (["--address", "0.0.0.0:0", "--allow-remote"], "needs TLS"),
        (["--max-worlds", "0"], "max_worlds = 0 is outside the allowed range"),
        (["--idle-timeout-s", "0"], "idle_timeout_s = 0.0 is outside the allowed range"),
    ],
)
def test_bad_flags_are_named(cli, args, words):
    r = cli("serve", *args, check=False)
    assert r.returncode == 2 and words in r.stderr, r.stderr
