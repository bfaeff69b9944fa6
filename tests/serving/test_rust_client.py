"""The server speaks to a second language: rust/flapmav-client (tonic, its messages
generated from the installed dm_env_rpc's descriptors) creates, joins, steps and destroys
a world, and what it reads equals, bit for bit, what the Python client and the local
vector env give for the same seed and actions. It also reports the server's refusals.

The client is built here with cargo (about a minute the first time). Needs the ``server``
extra and cargo; `make test` has both."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dm_env_rpc")

from flapmav_env import FlapMavVectorEnv  # noqa: E402
from flapmav_env.serving.remote import RemoteVectorEnv  # noqa: E402
from tests.servers import HOVER, running  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = ROOT / "rust" / "flapmav-client" / "Cargo.toml"


@pytest.fixture(scope="module")
def client():
    if shutil.which("cargo") is None:
        pytest.skip("no cargo")
    env = {**os.environ, "FLAPMAV_PYTHON": sys.executable}
    r = subprocess.run(
        ["cargo", "build", "--locked", "--quiet", "--manifest-path", str(MANIFEST)],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr
    return MANIFEST.parent / "target" / "debug" / "flapmav-client"


def pattern(step, n, a):
    """flapmav_client::pattern in float32 arithmetic."""
    i, j = np.meshgrid(np.arange(n), np.arange(a), indexing="ij")
    return ((7 * step + 3 * i + j) % 11).astype(np.float32) / np.float32(10.0) - np.float32(0.5)


def read(stdout):
    seen = {}
    for line in stdout.splitlines():
        name, *rest = line.split()
        if name in ("observation", "reward", "terminated", "truncated"):
            seen[(name, int(rest[0]))] = [float(v) for v in rest[1:]]
    return seen


def test_the_rust_client_flies_a_world_and_sees_what_python_sees(client):
    n, steps = 3, 25
    with running() as server:
        r = subprocess.run(
            [
                str(client),
                "--address",
                server.address,
                "--task",
                HOVER,
                "--num-envs",
                str(n),
                "--seed",
                "4",
                "--steps",
                str(steps),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        assert "destroyed world-" in r.stdout and server.servicer.world_count == 0
        seen = read(r.stdout)
        remote = RemoteVectorEnv(server.address, HOVER, n)
        local = FlapMavVectorEnv("Hover", n)
        try:
            obs, _ = remote.reset(seed=4)
            assert np.array_equal(np.float32(seen[("observation", 0)]).reshape(n, -1), obs)
            assert np.array_equal(obs, local.reset(seed=4)[0])
            for k in range(1, steps + 1):
                a = pattern(k, n, 5)
                got = remote.step(a)
                want = local.step(a)
                assert np.array_equal(np.float32(seen[("observation", k)]).reshape(n, -1), got[0])
                assert np.array_equal(np.float64(seen[("reward", k)]), got[1])
                assert np.array_equal(np.array(seen[("terminated", k)]) == 1.0, got[2])
                assert np.array_equal(np.array(seen[("truncated", k)]) == 1.0, got[3])
                assert all(np.array_equal(x, y) for x, y in zip(got[:4], want[:4]))
        finally:
            remote.close()


def test_the_rust_client_reports_a_refusal(client):
    with running() as server:
        r = subprocess.run(
            [str(client), "--address", server.address, "--task", "FlapMAV-Nope-v4"],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert r.returncode == 1 and "refused (google.rpc code 3)" in r.stderr and "'task'" in r.stderr


def test_the_load_benchmark_times_the_rust_client(client):
    from flapmav_env.benchmark import server_load

    with running() as server:
        row = server_load.rust(client, server.address, HOVER, 4, 20, timeout_s=60)
        assert server.servicer.world_count == 0
    assert row["mode"] == "remote, Rust client" and row["steps"] == 20
    assert row["vehicle_steps_per_s"] > 0 and 0 < row["p50_ms"] <= row["p99_ms"]
